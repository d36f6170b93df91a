# @package _global_
# The seed paper's Table 2 (memory: 0/3/5 retrieved experiences, original map), row "0-shot":
# +experiment=original_0shot at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: original_0shot
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t2_original_0shot
  table: 2
  kind: llm
  label: 0-shot
episode:
  trials: 10
