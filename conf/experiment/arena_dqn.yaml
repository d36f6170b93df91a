# @package _global_
# Paper Table 6 setting for the DQN baseline: the paper's DQN (absolute (x, y, u, v, c), 4
# compass actions) in the simulated real-world arena (+setup=arena: filament plume, unicycle
# turning at ≤ 0.3 rad/s, MQ-3, WindSonic, Eq. 7 speeds, the 5 fixed starts). It is trained in
# the arena itself, from random starts downwind of the source, on first use (into
# <cache_dir>/dqn/, reused afterwards); the compass headings are reached by turning, as on the
# Turtlebot.
#
#   python -m oslkit +experiment=arena_dqn                      (3000 training episodes: 33/50-50/50 by CPU; docs/arena.md)
#   python -m oslkit +experiment=arena_dqn policy.episodes=1000 (1000: 0/50, docs/arena.md)
defaults:
  - /setup/arena
  - override /policy: dqn
  - _self_

experiment: arena_dqn
policy:
  episodes: 3000
  train_if_missing: true
  train_experiment: train_dqn
  train_overrides:
    - +setup=arena
    - episode.start.mode=random
    - episode.start.x_range=[250,700]
    - episode.start.y_range=[-120,120]
  observation: absolute
