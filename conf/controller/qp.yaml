# vsrun's barrier QP (vsrun/control/controllers/qp.py): the kept task with high weight, the released
# features weighted by (1 - nu2) as eq. (24) does, the posture lowest; hard obstacle barriers with the
# obstacle velocity (d_s: the separation distance of barriers.margin_m and barriers.sp_*, docs/safety.md), hard
# table/floor barriers, a soft FOV, joint limits and speed limits as bounds. Infeasible steps relax only the
# obstacle dampers, by the least common rate, never the table (counted in qp_infeasible_steps).
defaults:
  - paper
  - _self_

kind: qp
posture_gain: 1.0
