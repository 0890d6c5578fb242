# A non-symmetric quadrilateral target, for the feature set s = (x_m, y_m, mu02, mu20, p_x, p_y), which is
# meant for non-symmetric objects (section III.D: on the symmetric rectangle its p_x, p_y rows vanish).
# Same pose and desired depth as the rectangle, so the case-study joint configurations apply unchanged.
defaults:
  - rectangle
  - _self_

corners:   # m, target frame, counter-clockwise
  - [-0.08, -0.05]
  - [0.075, -0.035]
  - [0.05, 0.06]
  - [-0.055, 0.04]
