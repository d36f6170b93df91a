# @package _global_
# The seed paper's Table 5 (LLM, moth and DQN on the flipped map), row "Moth-inspired method":
# +experiment=flipped_moth at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: flipped_moth
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t5_moth
  table: 5
  kind: moth
  label: Moth-inspired method
episode:
  trials: 10
