# @package _global_
# Paper Table 3, "Hint Only": the domain hint, fixed speed.
defaults:
  - original_3shot
  - _self_

experiment: hint_only
encoder:
  hint: true
motion:
  speed_rule: fixed
