# @package _global_
# The moth-inspired baseline on the flipped map: source and field mirrored across the x-axis.
defaults:
  - override /policy: moth
  - override /plume_source: windtunnel

experiment: flipped_moth
episode:
  trials: 100
plume_source:
  flip: true
