# @package _global_
# The LLM policy on the original map with 0 retrieved experiences per decision.
defaults:
  - original_3shot
  - _self_

experiment: original_0shot
retriever:
  k: 0
