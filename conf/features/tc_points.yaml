name: tc_points
