# @package _global_
# Paper Table 3, "Adaptive-Hint": adaptive speed (Eq. 3) and the domain hint in every scenario.
defaults:
  - original_3shot
  - _self_

experiment: adaptive_hint
encoder:
  hint: true
motion:
  speed_rule: adaptive
