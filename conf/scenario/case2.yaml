# Case 2 (section IV.B): the sphere passes close to the END EFFECTOR (camera), without occluding the target.
# First proposal (to be retuned with the controller): a lateral pass (world -y to +y) at 0.36 m/s between
# t = 3 s and t = 8 s, beside the camera on the far side (x = 0.67, camera at x = 0.55) and at the height
# of the camera housing (z = 0.57, lens at 0.542), i.e. behind the lens plane: against a straight joint
# interpolation q_init -> q_des over 3 s the closest surface distance is about 2 cm (link 7 / camera) at
# t = 5.5 s and the sphere stays more than 3 cm outside the 60 deg field of view.
name: case2
duration_s: 15.0
obstacles:
  - radius: 0.06
    waypoints:
      - [3.0, 0.67, -0.9, 0.57]
      - [8.0, 0.67, 0.9, 0.57]
