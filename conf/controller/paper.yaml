# Eq. (24) as published. nu1 from the case studies (rho1 = 0.3, rho2 = 0.05, alpha = 7);
# nu2 is not given in the paper: relax slightly earlier than the repulsion acts (see ControllerParams).
kind: paper
nu1: {rho1: 0.3, rho2: 0.05, alpha: 7.0, form: notes}
nu2: {rho1: 0.35, rho2: 0.10, alpha: 7.0, form: notes}
v_max: 5.0
pivot: false
abandon_threshold: 0.5
posture_gain: 0.0
joint_limit_gain: 0.0   # rad/s at a limit; > 0: joint-limit avoidance (lowest priority)
joint_limit_band: 0.35  # rad from a limit where the avoidance acts
fov_guard_px: 0.0   # px; > 0: nu2 shrinks as the FOV margin falls below this (visibility guard)
anticipation_s: 0.0   # s; > 0: nu sees the distance the obstacle will have closed in that time
pinv_eps: 0.005   # damping starts below this smallest singular value of the task Jacobian
pinv_lambda_max: 0.05
