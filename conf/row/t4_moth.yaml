# @package _global_
# The seed paper's Table 4 (LLM, moth and DQN on the original map), row "Moth-inspired method":
# +experiment=original_moth at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: original_moth
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t4_moth
  table: 4
  kind: moth
  label: Moth-inspired method
episode:
  trials: 10
