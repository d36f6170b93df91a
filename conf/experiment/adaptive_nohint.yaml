# @package _global_
# Paper Table 3, "Adaptive-No Hint": adaptive speed (Eq. 3), no domain hint.
defaults:
  - original_3shot
  - _self_

experiment: adaptive_nohint
encoder:
  hint: false
motion:
  speed_rule: adaptive
