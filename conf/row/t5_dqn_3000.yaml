# @package _global_
# The seed paper's Table 5 (LLM, moth and DQN on the flipped map), row "DQN, 3000 training episodes":
# +experiment=dqn_flipped policy.episodes=3000 at the paper's pace (+row/pace=paper),
# the paper's 10 trials.
defaults:
  - /experiment: dqn_flipped
  - /row/pace/paper
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t5_dqn_3000
  table: 5
  kind: dqn
  label: DQN, 3000 training episodes
episode:
  trials: 10
policy:
  episodes: 3000
  # trained at the same pace (its snapshot is kept apart from the ordinary one)
  train_overrides:
    - +row/pace=paper
