# @package _global_
# The seed paper's Table 6 (the real-world arena; here its simulated twin), row "Adaptive-Hint, 0-shot":
# +experiment=arena_adaptive_hint retriever.k=0,
# the paper's five runs: one from each of the five fixed starts.
defaults:
  - /experiment: arena_adaptive_hint
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t6_adaptive_hint_0shot
  table: 6
  kind: llm
  label: Adaptive-Hint, 0-shot
  starts: 5
episode:
  trials: 5
retriever:
  k: 0
