# A pose tracker: the obstacles' pose (sphere centres, capsule end points) sampled at rate_hz, delivered
# latency_s later with Gaussian noise (noise_std_m per axis), a frame lost with probability dropout; a Kalman
# filter (model cv | ca) predicts position, velocity and covariance to the control instant. Typed by
# vsrun.sensing.params.SensingParams; see docs/safety.md.
kind: tracked
rate_hz: 30.0
latency_s: 0.05
noise_std_m: 0.01
dropout: 0.0
model: cv
process_noise: 5.0            # m²/s³ (cv: white-noise acceleration), m²/s⁵ (ca: white-noise jerk)
initial_speed_std_mps: 1.0
