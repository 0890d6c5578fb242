defaults:
  - paper
  - _self_

kind: ibvs
