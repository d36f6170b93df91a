# @package _global_
# The seed paper's Table 6 (the real-world arena; here its simulated twin), row "Hint Only, 0-shot":
# +experiment=arena_hint_only retriever.k=0,
# the paper's five runs: one from each of the five fixed starts.
# A row of ours, not the paper's: the paper's Table 6 has no Hint Only 0-shot row.
defaults:
  - /experiment: arena_hint_only
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t6_hint_only_0shot
  table: 6
  kind: llm
  label: Hint Only, 0-shot
  starts: 5
  ours: the paper's Table 6 has no Hint Only 0-shot row
episode:
  trials: 5
retriever:
  k: 0
