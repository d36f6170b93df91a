# @package _global_
# The seed paper's Table 6 (the real-world arena; here its simulated twin), row "Moth-inspired method":
# +experiment=arena_moth,
# the paper's five runs: one from each of the five fixed starts.
# A row of ours, not the paper's: the paper's Table 6 has no moth row.
defaults:
  - /experiment: arena_moth
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t6_moth
  table: 6
  kind: moth
  label: Moth-inspired method
  starts: 5
  ours: the paper's Table 6 has no moth row
episode:
  trials: 5
