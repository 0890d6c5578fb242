defaults:
  - paper
  - _self_

kind: additive
