# @package _global_
# The seed paper's Table 3 (the adaptive speed (Eq. 3) and the domain hint, original map), row "Adaptive-Hint":
# +experiment=adaptive_hint at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
# `reproduce` runs it as one job with t2_original_3shot (the same config: tests/test_reproduce.py).
defaults:
  - /experiment: adaptive_hint
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t3_adaptive_hint
  table: 3
  kind: llm
  label: Adaptive-Hint
  same_job_as: t2_original_3shot
episode:
  trials: 10
