# @package _global_
# The seed paper's Table 3 (the adaptive speed (Eq. 3) and the domain hint, original map), row "Adaptive-No Hint":
# +experiment=adaptive_nohint at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: adaptive_nohint
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t3_adaptive_nohint
  table: 3
  kind: llm
  label: Adaptive-No Hint
episode:
  trials: 10
