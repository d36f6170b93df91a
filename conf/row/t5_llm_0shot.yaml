# @package _global_
# The seed paper's Table 5 (LLM, moth and DQN on the flipped map), row "(LLM) Adaptive-Hint (0-shot)":
# +experiment=flipped_0shot at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: flipped_0shot
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t5_llm_0shot
  table: 5
  kind: llm
  label: "(LLM) Adaptive-Hint (0-shot)"
episode:
  trials: 10
