# The camera in the loop: rendered 320 x 240 frames at 30 Hz, each used one frame after its capture,
# the target's region segmented and its pixel moments servoed on (camera.features: region), the features
# predicted between frames (camera.between_frames: predict).
defaults:
  - default
  - _self_

source: image
width: 320
height: 240
rate_hz: 30.0
latency_frames: 1
