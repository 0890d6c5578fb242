# Case 1 (section IV.B): a 0.06 m sphere passes close to the ELBOW during servoing.
# First proposal (to be retuned with the controller): a straight lateral pass (world -y to +y) at
# 0.36 m/s between t = 3 s and t = 8 s, 0.145 m above joint 4 at q_des (elbow at (0.16, 0, 0.677)).
# Against a straight joint interpolation q_init -> q_des over 3 s the closest surface distance is 2.0 cm,
# on link 4, at t = 5.5 s. Rows: [t (s), x, y, z (m, world)]; held before the first and after the last.
name: case1
duration_s: 15.0
obstacles:
  - radius: 0.06
    waypoints:
      - [3.0, 0.16, -0.9, 0.822]
      - [8.0, 0.16, 0.9, 0.822]
