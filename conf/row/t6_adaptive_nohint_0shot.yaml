# @package _global_
# The seed paper's Table 6 (the real-world arena; here its simulated twin), row "Adaptive-No Hint, 0-shot":
# +experiment=arena_adaptive_nohint retriever.k=0,
# the paper's five runs: one from each of the five fixed starts.
defaults:
  - /experiment: arena_adaptive_nohint
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t6_adaptive_nohint_0shot
  table: 6
  kind: llm
  label: Adaptive-No Hint, 0-shot
  starts: 5
episode:
  trials: 5
retriever:
  k: 0
