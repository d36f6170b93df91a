# @package _global_
# The moth-inspired baseline on the paper's wind tunnel (original map), 100 random downwind starts.
defaults:
  - override /policy: moth
  - override /plume_source: windtunnel

experiment: original_moth
episode:
  trials: 100
plume_source:
  flip: false
