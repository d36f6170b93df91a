# @package _global_
# The seed paper's Table 5 (LLM, moth and DQN on the flipped map), row "(LLM) Adaptive-Hint (3-shot)":
# +experiment=flipped_3shot at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: flipped_3shot
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t5_llm
  table: 5
  kind: llm
  label: "(LLM) Adaptive-Hint (3-shot)"
episode:
  trials: 10
