# Aggressive rule set: same structure as on.yaml, but it acts earlier and harder.
# Twice the gain, "near" reaches 0.15 m, the arm gets the full rate (VN/VP) already at medium distance
# and the wrist/camera acts at medium distance too (N/P). Use when the obstacle is fast (the feasibility
# note: 0.5 m/s passes broke rho2 for the published law).
enabled: true
gain: 0.6              # 1/s: d ln(variance_des)/dt for planner output 1 (then scaled by nu2)
nu2_min: 0.001         # no change below this nu2 (no interaction)
lever_scale: 0.04      # m of control-point motion per unit relative variance decrease -> config = +-1
damping: 0.001         # lambda of the damped (L1 J)^+ used for the config input
output_resolution: 401 # output samples for the centroid
bounds:
  fov_min_px: 30.0     # below this image-border margin the desired variance may not increase
  z_min: 0.12          # m: camera depth range (no increase at/below z_min, no decrease at/beyond z_max)
  z_max: 0.60

inputs:
  # Fig. 5. Surface distance robot-obstacle (m): shifted outwards with respect to on.yaml.
  distance:
    universe: [0.0, 0.5]
    terms:
      near: {trapmf: [0.0, 0.0, 0.08, 0.15]}
      medium: {trimf: [0.08, 0.15, 0.3]}
      far: {trapmf: [0.15, 0.3, 0.5, 0.5]}
  # Figs. 3, 4, 6. Angle (deg) between the link overhead direction (pointing up) and P->O.
  # Complementary ramps: at 90 deg (obstacle beside the link) above = below = 0.5 and the symmetric
  # rules cancel, since moving the link up or down does not help against a lateral pass.
  side:
    universe: [0.0, 180.0]
    terms:
      above: {trapmf: [0.0, 0.0, 60.0, 120.0]}
      below: {trapmf: [60.0, 120.0, 180.0, 180.0]}
  # Exposed link index (0 base, 1..7 arm links, 8 camera body). The input is an integer: the plateaus
  # make the classes crisp at integers. base: link 0 is fixed and link 1 only spins about its own axis.
  # arm (2..5, shoulder to elbow, case 1 of the paper): moved indirectly by the camera retraction.
  # wrist (6..8, wrist and camera, case 2): the retraction moves it directly, so a milder rate suffices
  # and a large approach would cost field of view.
  link:
    universe: [0.0, 8.0]
    terms:
      base: {trapmf: [0.0, 0.0, 1.0, 1.5]}
      arm: {trapmf: [1.0, 1.5, 5.0, 5.5]}
      wrist: {trapmf: [5.0, 5.5, 8.0, 8.0]}
  # Fig. 7. Normalised lever: how a camera retraction moves the exposed point along the overhead
  # direction in the current posture (+1: lifts it, -1: lowers it, 0: no lever). The 1st and 4th
  # situations of Fig. 7 are "lowers" and "lifts" (Fig. 2 top and bottom). The plateau of "none"
  # (|config| <= 0.05) is a dead band: a negligible lever gives exactly no change.
  config:
    universe: [-1.0, 1.0]
    terms:
      lowers: {trapmf: [-1.0, -1.0, -0.4, -0.05]}
      none: {trapmf: [-0.2, -0.05, 0.05, 0.2]}
      lifts: {trapmf: [0.05, 0.4, 1.0, 1.0]}

# Fig. 8. Normalised rate of the desired variance: VN = retract fast ... VP = approach fast.
output:
  universe: [-1.0, 1.0]
  terms:
    VN: {trimf: [-1.0, -1.0, -0.5]}
    N: {trimf: [-1.0, -0.5, 0.0]}
    Z: {trimf: [-0.5, 0.0, 0.5]}
    P: {trimf: [0.0, 0.5, 1.0]}
    VP: {trimf: [0.5, 1.0, 1.0]}

# Fig. 2: retract (decrease the variance) when the retraction moves the link away from the obstacle,
# i.e. obstacle above and retraction lowers the link, or below and it lifts it; approach in the two
# mirrored cases; "0" when changing the variance cannot help (far, no lever, base link).
rules:
  - {if: {distance: far}, then: Z}
  - {if: {config: none}, then: Z}
  - {if: {link: base}, then: Z}
  - {if: {distance: near, link: arm, side: above, config: lowers}, then: VN}
  - {if: {distance: near, link: arm, side: above, config: lifts}, then: VP}
  - {if: {distance: near, link: arm, side: below, config: lowers}, then: VP}
  - {if: {distance: near, link: arm, side: below, config: lifts}, then: VN}
  - {if: {distance: medium, link: arm, side: above, config: lowers}, then: VN}
  - {if: {distance: medium, link: arm, side: above, config: lifts}, then: VP}
  - {if: {distance: medium, link: arm, side: below, config: lowers}, then: VP}
  - {if: {distance: medium, link: arm, side: below, config: lifts}, then: VN}
  - {if: {distance: near, link: wrist, side: above, config: lowers}, then: VN}
  - {if: {distance: near, link: wrist, side: above, config: lifts}, then: VP}
  - {if: {distance: near, link: wrist, side: below, config: lowers}, then: VP}
  - {if: {distance: near, link: wrist, side: below, config: lifts}, then: VN}
  - {if: {distance: medium, link: wrist, side: above, config: lowers}, then: N}
  - {if: {distance: medium, link: wrist, side: above, config: lifts}, then: P}
  - {if: {distance: medium, link: wrist, side: below, config: lowers}, then: P}
  - {if: {distance: medium, link: wrist, side: below, config: lifts}, then: N}
