# Case 1 (section IV.B): a 0.06 m sphere passes close to the ELBOW during servoing. Where it passes depends on
# the arm's geometry: each conf/robot/<name>.yaml places it (cases.case1, with its derivation).
name: case1
duration_s: 15.0
obstacles: ${robot.cases.case1}
