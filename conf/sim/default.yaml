physics_dt: 0.001
control_rate_hz: 100.0
