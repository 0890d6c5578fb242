# A depth camera fixed in the cell, Kinect-like: ray-cast by MuJoCo at rate_hz, delivered latency_s later, noise
# depth_noise_per_m * z^2, invalid pixels; the static scene and the robot's own capsules are filtered out, and the
# distances to what is left count the occluded space behind each pixel as occupied (Flacco et al.). The cluster's
# centroid is tracked by the Kalman filter (model, process_noise), which gives the obstacle velocity. Typed by
# vsrun.sensing.params.SensingParams; see docs/safety.md.
kind: depth
rate_hz: 30.0
latency_s: 0.05
model: cv
process_noise: 5.0
initial_speed_std_mps: 1.0
camera_position: [2.0, -1.2, 1.5]   # m, world
camera_look_at: [0.3, 0.0, 0.6]     # m, world (z up)
width: 160                          # px (a Kinect's depth modes: 80x60, 320x240, 640x480)
height: 120
fovy_deg: 43.0                      # vertical (Kinect: about 57 x 43 deg)
min_range_m: 0.5
max_range_m: 4.5
depth_noise_per_m: 0.0015           # sigma(z) = 0.0015 z^2: 1.5 mm at 1 m, 3.8 cm at 5 m (Khoshelham and Elberink 2012)
invalid_share: 0.01                 # pixels with no return, at random
noise_sigmas: 3.0                   # the occupied space starts this many sigma in front of a reading
roi_m: 0.4                          # distances are resolved up to this far from the robot
cluster_std_m: 0.01                 # measurement noise of the cluster centroid in the Kalman filter
