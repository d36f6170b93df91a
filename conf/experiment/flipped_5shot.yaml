# @package _global_
# The LLM policy on the flipped map (source and field mirrored) with 5 experiences from the
# memory built on the original map: a test of generalisation (paper Table 2).
defaults:
  - original_5shot
  - _self_

experiment: flipped_5shot
plume_source:
  flip: true
