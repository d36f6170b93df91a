# @package _global_
# The seed paper's Table 2 (memory: 0/3/5 retrieved experiences, original map), row "3-shot":
# +experiment=original_3shot at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: original_3shot
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t2_original_3shot
  table: 2
  kind: llm
  label: 3-shot
episode:
  trials: 10
