#!/usr/bin/env bash
# Reproduces Figs. 9-12 of the paper (section IV.B, case 1: the obstacle passes close to the ELBOW
# during servoing), with the `case1` preset (features s', eq. (24) controller, fuzzy planner on):
#   figures/snapshots.png          Fig. 9   the arm and the obstacle rendered around the interaction
#   figures/distance_nu.png        Fig. 10  distance robot-obstacle with rho1, rho2, and nu1, nu2
#   figures/centroid_variance.png  Fig. 11  centroid and variance features with their desired values
#   figures/paths.png              Fig. 12  camera 3-D path and image-plane corner trajectories
# Usage: experiments/fig10_12_case1.sh [HYDRA OVERRIDES...]   e.g. record=off, gains.gamma1=5
# Takes about a minute (15 s of simulated time at 1 kHz, then the recording and the figures).
source "$(dirname "$0")/_common.sh"
run_case case1 "$@"
