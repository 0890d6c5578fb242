# A sphere (a hand) crosses the line of sight between the eye-in-hand camera and the target after the task has
# converged: a lateral pass (world -y to +y) at 0.4 m/s, 12 cm above the target face and 12 cm below the lens
# (camera at z = 0.542 over the target centre at z = 0.30), straight through the camera-target cone.
# With camera.source=image the target is partly or wholly hidden for about half a second.
name: occlusion
duration_s: 15.0
obstacles:
  - radius: 0.04
    waypoints:
      - [8.0, 0.55, -0.6, 0.42]
      - [11.0, 0.55, 0.6, 0.42]
