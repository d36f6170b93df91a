# @package _global_
# The seed paper's Table 5 (LLM, moth and DQN on the flipped map), row "(LLM) Adaptive-No Hint (3-shot)":
# +experiment=adaptive_nohint plume_source.flip=true at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: adaptive_nohint
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t5_llm_nohint
  table: 5
  kind: llm
  label: "(LLM) Adaptive-No Hint (3-shot)"
episode:
  trials: 10
plume_source:
  flip: true
