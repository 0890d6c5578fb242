# vsrun's extension of eq. (24), then a barrier filter (vsrun/control/controllers/extended.py): the command
# closest to the extended law's that keeps qp's hard obstacle/table/floor barriers and joint bounds.
# The extended law:
# - anticipation: nu1 and nu2 see the distance the obstacle will have closed in 0.4 s (the paper,
#   section III.C: "more wise to include also the direction and velocity of the obstacle");
# - pivot repulsion (Flacco et al. 2012): escape across the obstacle's path;
# - a lowest-priority posture term in the null space of the full visual task (returns the arm's posture),
#   and joint-limit avoidance (also in the kept task's null space during interaction).
defaults:
  - paper
  - _self_

kind: extended
anticipation_s: 0.4
pivot: true
posture_gain: 1.0
joint_limit_gain: 2.0
