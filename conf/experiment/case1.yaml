# @package _global_
# Paper, section IV.B, case 1: the obstacle passes close to the elbow during the servoing.
defaults:
  - override /features: s_prime
  - override /scenario: case1
  - override /controller: paper
  - override /gains: paper
  - override /fuzzy: "on"

experiment_name: case1
