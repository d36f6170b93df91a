# What oslkit's report needs, beyond the published numbers, to set this paper's tables beside our
# runs and check its claims (the schema: docs/reproduce.md, "Adding a paper"). The numbers
# themselves are paper_tables.yaml, a copy of ../shared/data/paper_tables.yaml value for value
# (tests/report/test_paper_data.py); nothing here repeats one of them.
name: seed_paper
title: "Reproduction of the seed paper's Tables 2-6"
paper: "the seed paper: a knowledge-driven LLM framework for odor source localization, with a memory of experiences"
data: paper_tables.yaml
# the row configs (a folder beside this file, or pkg://package/folder): one per published row
# (row.label = the paper's label) and the rows we add (row.ours says why)
rows: pkg://oslkit.conf/row

# Tables that share a setup: a time limit implied by one table's rows applies to the others
setups:
  - name: the simulated wind tunnel
    tables: [2, 3, 4, 5]
  - name: the real arena
    tables: [6]

tables:
  2:
    heading: "Table 2: the memory (0, 3 or 5 retrieved experiences), original map"
    ours_heading: "Beyond the paper: the same memory levels on the flipped map"
  3:
    heading: "Table 3: the adaptive speed (Eq. 3) and the domain hint, original map (all 3-shot)"
  4:
    heading: "Table 4: the LLM framework, the moth-inspired method and DQN, original map"
  5:
    heading: "Table 5: the LLM framework, the moth-inspired method and DQN, flipped map"
  6:
    heading: "Table 6: our simulated twin of the arena (+setup=arena) beside the paper's real robot (Turtlebot3 in the 8.2 m × 3.3 m arena)"
    ours_heading: "Rows of ours: not in the paper's Table 6"
    robot_heading: "On the real robot (+setup=turtlebot3): kept apart from the twin's rows"
    # the data file gives Table 6's SR as a fraction; its 'about' says how many runs made it
    paper_trials: 5
    paper_trials_from: "five runs per setting"
    paper_starts: "one run from each of its five start positions"

# The paper's claims, each checked on our rows (the rule: docs/reproduce.md, "The claims").
#   beats: [A, B]       A's success rate is higher than B's
#   matches: A          the paper's success rate for A lies inside our 95 % interval
#   more_than: [A, x]   A's success rate is above x
claims:
  - id: memory_3shot_best
    claim: "Three retrieved experiences work best: 3-shot beats 0-shot and 5-shot on the original map"
    tables: [2]
    checks:
      - beats: [t2_original_3shot, t2_original_0shot]
      - beats: [t2_original_3shot, t2_original_5shot]
  - id: adaptive_hint_best
    claim: "Adaptive-Hint beats Adaptive-No Hint and Hint Only"
    tables: [3]
    checks:
      - beats: [t3_adaptive_hint, t3_adaptive_nohint]
      - beats: [t3_adaptive_hint, t3_hint_only]
  - id: llm_beats_baselines
    claim: "On the original map the LLM framework beats the moth-inspired method and DQN at every training length"
    tables: [4]
    checks:
      - beats: [t4_llm, t4_moth]
      - beats: [t4_llm, t4_dqn_1000]
      - beats: [t4_llm, t4_dqn_3000]
      - beats: [t4_llm, t4_dqn_5000]
  - id: dqn_fails_flipped
    claim: "On the flipped map DQN fails at every training length (0/10), while the LLM framework keeps most of its success"
    tables: [5]
    checks:
      - matches: t5_dqn_1000
      - matches: t5_dqn_3000
      - matches: t5_dqn_5000
      - more_than: [t5_llm, 0.5]
  - id: moth_both_maps
    claim: "The moth-inspired method finds the source in about 7 of 10 trials on both maps"
    tables: [4, 5]
    checks:
      - matches: t4_moth
      - matches: t5_moth
  - id: arena_memory_helps
    claim: "In the arena, memory helps: with 3 retrieved experiences Adaptive-Hint and Adaptive-No Hint find the source in all five runs, against 4 of 5 without"
    tables: [6]
    checks:
      - beats: [t6_adaptive_hint_3shot, t6_adaptive_hint_0shot]
      - beats: [t6_adaptive_nohint_3shot, t6_adaptive_nohint_0shot]
  - id: arena_memory_all_found
    claim: "In the arena every configuration with memory (3 or 5 experiences) finds the source in all five runs"
    tables: [6]
    checks:
      - matches: t6_adaptive_hint_3shot
      - matches: t6_adaptive_hint_5shot
      - matches: t6_adaptive_nohint_3shot
      - matches: t6_hint_only_3shot
  - id: arena_llm_beats_dqn
    claim: "In the arena the LLM framework does better than DQN (the paper's text and its Fig. 20; no numbers)"
    tables: [6]
    checks:
      - beats: [t6_adaptive_hint_3shot, t6_dqn]
