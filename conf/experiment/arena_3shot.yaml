# @package _global_
# The LLM policy (3 retrieved experiences per decision, the domain hint, Eq. 7 speeds) in the
# simulated real-world arena: paper Table 6's LLM setting. Offline by default (SmolLM2-135M,
# ~4 s a decision on a CPU; point it at a real model with llm_backend=litellm …).
#
# The memory is the arena's own: built on first use under ${cache_dir}/memory/arena_moth by the
# moth teacher from 20 episodes started at random downwind positions (not the five test starts),
# driven by the counter-turning moth rule (arena_moth's policy) so that they cover the arena; the
# teacher labels each step with the paper's rule: 0 (surge) above the threshold, else 1 (cast).
defaults:
  - original_3shot
  - /setup/arena
  - _self_

experiment: arena_3shot
encoder:
  hint: true
retriever:
  k: 3
  path: ${cache_dir}/memory/arena_moth
  build_overrides:
    - +setup=arena
    - policy=moth_alternate
    - policy.threshold=${motion.concentration_threshold}
    - episode.trials=20
    - episode.start.mode=random
    - episode.start.x_range=[250,760]
    - episode.start.y_range=[-130,130]
