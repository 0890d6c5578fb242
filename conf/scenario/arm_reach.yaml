# A person standing at the far edge of the table reaches for the target the camera looks at: a human arm
# (upper arm, forearm, hand capsules from the shoulder, vsrun.sim.obstacles.HumanArmSpec) in a minimum-jerk
# reach of peak wrist speed 1 m/s from t = 3 s, holds 0.5 s over the target and comes back; the elbow
# points sideways.
name: arm_reach
duration_s: 12.0
obstacles: []
arms:
  - shoulder: [0.98, 0.15, 0.72]
    rest: [1.0, 0.2, 0.35]
    goal: [0.62, 0.05, 0.38]
    t_start: 3.0
    peak_speed_mps: 1.0
    hold_s: 0.5
    elbow_hint: [0.0, 1.0, -1.0]  # sideways (+y) and down: straight down lies along the hanging arm
