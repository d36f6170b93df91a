# @package _global_
# The seed paper's Table 2 (memory: 0/3/5 retrieved experiences, original map), row "5-shot, flipped map":
# +experiment=flipped_5shot at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
# A row of ours, not the paper's: the paper's Table 2 has the original map only.
defaults:
  - /experiment: flipped_5shot
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t2_flipped_5shot
  table: 2
  kind: llm
  label: 5-shot, flipped map
  ours: the paper's Table 2 has the original map only
episode:
  trials: 10
