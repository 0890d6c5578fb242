# Planar rectangle target lying face-up on the table (section IV.B): the defaults of
# vsrun/sim/scene.py:TargetSpec, 0.16 x 0.10 m (long side, width, along the target x axis), its visible face
# centred at (0.55, 0, 0.30) m in the world, seen from depth_des = 0.2422 m (the desired camera-target distance
# that reproduces eq. 30). Yaw 180 deg makes the desired camera x axis point back towards the robot, so the
# desired q7 is near 0 (with yaw 0 it would be near 180 deg, beyond the +-170 deg limit: docs/derivations.md).
yaw_deg: 180.0
