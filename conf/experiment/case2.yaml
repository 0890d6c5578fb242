# @package _global_
# Paper, section IV.B, case 2: the obstacle passes close to the end effector (no occlusion).
defaults:
  - override /features: s_prime
  - override /scenario: case2
  - override /controller: paper
  - override /gains: paper
  - override /fuzzy: "on"

experiment_name: case2
