defaults:
  - paper
  - _self_

kind: abandon
