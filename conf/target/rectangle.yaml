# Planar rectangle target lying face-up on the table (section IV.B). Long side (width) along the target
# x axis; yaw 180 deg makes the desired camera x axis point back towards the robot, so the desired q7
# is near 0 (with yaw 0 it would be near 180 deg, beyond the +-170 deg limit: docs/derivations.md).
width: 0.16     # m
height: 0.10    # m
center: [0.55, 0.0, 0.30]   # m, world, centre of the visible face
yaw_deg: 180.0
depth_des: 0.2422   # m, desired camera-target distance that reproduces eq. (30)
