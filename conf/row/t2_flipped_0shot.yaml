# @package _global_
# The seed paper's Table 2 (memory: 0/3/5 retrieved experiences, original map), row "0-shot, flipped map":
# +experiment=flipped_0shot at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
# A row of ours, not the paper's: the paper's Table 2 has the original map only.
# `reproduce` runs it as one job with t5_llm_0shot (the same config: tests/test_reproduce.py).
defaults:
  - /experiment: flipped_0shot
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t2_flipped_0shot
  table: 2
  kind: llm
  label: 0-shot, flipped map
  ours: the paper's Table 2 has the original map only
  same_job_as: t5_llm_0shot
episode:
  trials: 10
