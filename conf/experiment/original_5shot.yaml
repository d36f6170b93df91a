# @package _global_
# The LLM policy on the original map with 5 retrieved experiences per decision.
defaults:
  - original_3shot
  - _self_

experiment: original_5shot
retriever:
  k: 5
