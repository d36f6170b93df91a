# @package _global_
# The seed paper's Table 3 (the adaptive speed (Eq. 3) and the domain hint, original map), row "Hint Only":
# +experiment=hint_only at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: hint_only
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t3_hint_only
  table: 3
  kind: llm
  label: Hint Only
episode:
  trials: 10
