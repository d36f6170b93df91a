# @package _global_
# The seed paper's Table 4 (LLM, moth and DQN on the original map), row "(LLM) Adaptive-Hint (3-shot)":
# +experiment=adaptive_hint at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
# `reproduce` runs it as one job with t3_adaptive_hint (the same config: tests/test_reproduce.py).
defaults:
  - /experiment: adaptive_hint
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t4_llm
  table: 4
  kind: llm
  label: "(LLM) Adaptive-Hint (3-shot)"
  same_job_as: t3_adaptive_hint
episode:
  trials: 10
