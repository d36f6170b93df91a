# @package _global_
# The moth surge/cast rule on a measured field: the PIVMat air jet (LaVision DaVis .vc7, three
# snapshots replayed in turn, shared data from the pivpy project; see docs/piv.md).
#
# In the files' calibrated frame (DaVis scales, y up) the nozzle sits below the bottom edge of
# the 23 cm × 23 cm window and the jet flows along +y, decaying from ~13 m/s at y ≈ 0 to ~8 m/s
# at the top, its centreline near x = −20 mm. Map units are millimetres (unit_m = 0.001); the
# source is the nozzle region on the bottom edge, (−20, 0) mm. Robots start downstream (higher
# y) on the jet and must come within 20 mm of it. The measured files are not shipped with
# oslkit (they are the pivpy project's, under its licence): give their folder,
#
#   python -m oslkit +experiment=jet_moth plume_source.path=/path/to/pivmat_jet
defaults:
  - override /policy: moth
  - override /plume_source: piv

experiment: jet_moth
plume_source:
  # required: the folder of B00001.VC7 … B00003.VC7 (docs/piv.md)
  path: ""
  data_help: >-
    +experiment=jet_moth replays the PIVMat air-jet snapshots B00001.VC7 … B00003.VC7 (LaVision
    DaVis 7), which oslkit does not ship: get them from the pivpy project (repository
    alexlib/pivpy, folder pivpy/data, BSD licence) or the PIVMat toolbox samples and
    give their folder with plume_source.path=/path/to/pivmat_jet (docs/piv.md)
  unit_m: 0.001
  source_x: -20.0
  source_y: 0.0
  # |V| of the measured vectors (paper Eq. 2); the wind in the uncomputed bottom-left corner is
  # the nearest measured vector
  concentration: speed
policy:
  # the jet core carries 5–13 m/s, the entrained surroundings under 1 m/s
  threshold: 2.0
motion:
  # 5 mm per 1 s step on a 233 mm field (the paper's 0.04 m/s is for a 2 m tunnel)
  speed_mps: 0.005
episode:
  trials: 50
  time_limit_s: 300
  success_radius_m: 0.02
  start:
    mode: random
    x_range: [-35.0, -5.0]
    y_range: [150.0, 210.0]
    heading_deg: -90
    positions: []
