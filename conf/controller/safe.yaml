# vsrun's extension of eq. (24): pivot repulsion (Flacco et al. 2012) and a lowest-priority posture term.
defaults:
  - paper
  - _self_

pivot: true
posture_gain: 1.0
