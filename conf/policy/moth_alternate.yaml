# The moth rule with counter-turning: the cast side switches when the plume is lost and after
# each sweep, sweeps doubling from 10 steps (a widening zigzag).
defaults:
  - moth
  - _self_

mode: alternate
sweep_steps: 10
sweep_growth: 2.0
