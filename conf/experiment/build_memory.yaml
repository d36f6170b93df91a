# @package _global_
# Build the memory of experiences for the LLM and knn policies (paper Sec. 3.2): the moth rule
# drives 20 episodes on the ORIGINAL map (flipped-map runs then test generalisation), every
# step's scenario text is labelled by the moth teacher and embedded with all-MiniLM-L6-v2, and
# at most 2000 distinct experiences are stored in <run folder>/memory (or task.path=DIR).
#
#   python -m oslkit +experiment=build_memory task.path=memories/original
defaults:
  - override /task: build_memory
  - override /encoder: scenario
  - override /policy: moth
  - override /plume_source: windtunnel

experiment: build_memory
plume_source:
  flip: false
episode:
  trials: 20
output:
  plot: false
task:
  max_experiences: 2000
