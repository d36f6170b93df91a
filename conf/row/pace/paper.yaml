# @package _global_
# The pace the seed paper's simulation tables (2-5) imply, for the wind tunnel: the rows of
# Tables 2-5 (conf/row/t2_*.yaml ... t5_*.yaml) run with it, and their DQNs train with it; add it
# to any wind-tunnel run with +row/pace=paper. The ordinary experiments keep their own pace
# (0.04 m/s, 1 s steps, 400 s). The evidence and the computations: docs/reproduce.md, "Speed,
# time step and time limit"; tests/report/test_paper_data.py checks each value against the
# paper's data file (oslkit/seed_paper/paper_tables.yaml).
#
# * motion.speed_mps 0.21: Table 3's "Hint Only" row, the paper's one row at a fixed speed
#   (no Eq. 3), travelled 1.44 m in 6.8 s on average: 1.44 / 6.8 = 0.212 m/s. (Its adaptive rows
#   average 0.14-0.17 m/s, as the adaptive rule slows a robot down in the plume.)
# * episode.time_limit_s 99: Table 5's three DQN rows found the source in 0 of 10 trials and list
#   a search time of 99 s each: every trial ran to the limit.
# * dt_s 0.25: the paper states no time step. At 0.21 m/s a 1 s step is 21 cm, twice the 10 cm
#   success radius (the ordinary experiments step 4 cm); 0.25 s keeps a step at 5.25 cm. The wind
#   tunnel's frames then come every 0.25 s (400 frames: the same 100 s cycle, the same flow).
dt_s: 0.25
motion:
  speed_mps: 0.21
episode:
  time_limit_s: 99
plume_source:
  frame_dt_s: 0.25
  n_frames: 400
