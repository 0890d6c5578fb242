# Case 2 (section IV.B): the sphere passes close to the END EFFECTOR (camera), without occluding the target.
# Where it passes depends on the arm's geometry: each conf/robot/<name>.yaml places it (cases.case2).
name: case2
duration_s: 15.0
obstacles: ${robot.cases.case2}
