#!/usr/bin/env bash
# Reproduces Figs. 13-16 of the paper (section IV.B, case 2: the obstacle passes close to the END
# EFFECTOR, no occlusion), with the `case2` preset (features s', eq. (24) controller, fuzzy planner on):
#   figures/distance_nu.png        Fig. 14  distance robot-obstacle with rho1, rho2, and nu1, nu2
#   figures/centroid_variance.png  Fig. 15  centroid and variance features with their desired values
#   figures/paths.png              Fig. 16  camera 3-D path and image-plane corner trajectories
#   figures/snapshots.png          Fig. 13  the arm and the obstacle rendered around the interaction
#   recording.rrd                  the whole scene over time: vsrun view
# Usage: experiments/fig13_16_case2.sh [HYDRA OVERRIDES...]
source "$(dirname "$0")/_common.sh"
run_case case2 "$@"
