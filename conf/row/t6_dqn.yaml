# @package _global_
# The seed paper's Table 6 (the real-world arena; here its simulated twin), row "DQN, 5000 training episodes":
# +experiment=arena_dqn policy.episodes=5000,
# the paper's five runs: one from each of the five fixed starts.
# A row of ours, not the paper's: the paper shows its arena DQN (5000 training episodes) only as trajectories (its Fig. 20), with no numbers.
defaults:
  - /experiment: arena_dqn
  - _self_

row:
  paper: "pkg://oslkit.seed_paper"
  id: t6_dqn
  table: 6
  kind: dqn
  label: DQN, 5000 training episodes
  starts: 5
  ours: the paper shows its arena DQN (5000 training episodes) only as trajectories (its Fig. 20), with no numbers
episode:
  trials: 5
policy:
  episodes: 5000
