# tc stacked over the image points of eq. (3): tc's alpha resolves the half turn, the points the tilts that
# P_x, P_y cannot tell apart (docs/poses.md).
name: tc_points
