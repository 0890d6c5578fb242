# @package _global_
# The safety campaign (`vsrun campaign`): seeded random obstacle passes on a preset's scene, every pass run
# with each controller. Typed by vsrun/app/campaign.py (schema `campaign_schema`); override a key with
# `vsrun campaign campaign.generator.speed_mps=[0.2,0.5]`. See docs/campaign.md.
defaults:
  - /campaign_schema
  - _self_

n: 100
seed: 0
preset: case1                   # the episode's scene, start and goal (case1 | case2 | none)
controllers: [paper, ibvs, abandon, additive, extended]
reference: evade                # run first on every pass: where it breaks rho2 the pass is `unavoidable`
dry_run_controller: ibvs        # the obstacle-free run whose configurations the passes aim at
sensing: [oracle]                # every controller under each (conf/sensing/); runs named controller@sensing
worst: 2                        # recordings (worst/*.rrd) of the passes with the smallest distance, per controller

generator:
  speed_mps: [0.1, 1.0]
  radius_m: [0.04, 0.10]
  gap_max_m: 0.45               # surface gap uniform in [-(r + R), 0.45]: aimed at the axis .. well beyond rho1
  during_share: 0.5             # timed during the convergence of the dry run, the rest after it
  earliest_s: 0.3
  after_window_s: 4.0
  start_clearance_m: 0.4        # at t = 0 the obstacle is at least this far along its path from the closest point
  start_distance_m: 0.3         # and at least this far from every link (surface distance): it never starts on the robot
  two_obstacle_share: 0.15
  second_offset_s: [-1.0, 1.0]
  camera_share: 0.1             # passes aimed at the camera body
  occlusion_share: 0.0          # passes crossing the camera-target line of sight (they occlude camera.source=image)
  extent_m: 3.0                 # the path runs this far before and after the closest approach (out of the workspace)
  leave_distance_m: 0.5         # the episode lasts until the obstacle is this far past the closest point,
  resume_window_s: 3.0          # plus this for the resumption of the task,
  max_duration_s: 14.0          # at most this
  arm_share: 0.25               # passes that are a human arm's minimum-jerk reach (docs/safety.md)
  arm_target_share: 0.5         # of those, reaches for the target on the table; the others for a point of the body
  arm_speed_mps: [0.5, 2.0]     # peak wrist speed of a reach
