# @package _global_
# Paper Table 6, "Moth": the moth surge/cast rule in the simulated real-world arena
# (+setup=arena: filament plume, unicycle, MQ-3, WindSonic, 5 fixed starts; docs/arena.md).
# It surges while the MQ-3 reads more than the Eq. 7 threshold above its baseline, and casts with
# counter-turning (moth_alternate: the side switches when the plume is lost and after sweeps of
# 10, 20, 40… steps). The paper's one-sided cast (policy.mode=fixed: always α + 90°) drives
# every robot into the arena's +y wall within ~25 s (0 of 10 found the source; docs/arena.md).
#
#   python -m oslkit +experiment=arena_moth episode.trials=50
defaults:
  - /setup/arena
  - override /policy: moth_alternate
  - _self_

experiment: arena_moth
policy:
  threshold: ${motion.concentration_threshold}
