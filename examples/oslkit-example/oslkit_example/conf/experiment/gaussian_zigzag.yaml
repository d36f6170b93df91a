# @package _global_
# The zigzag policy on the Gaussian plume, with the opt-in geofence. This folder is package data
# of oslkit-example and the plugin registers it (register_config_dirs), so after pip install:
#   python -m oslkit +experiment=gaussian_zigzag
defaults:
  - /sensor@sensors.fence: geofence
  - override /plume_source: gaussian
  - override /policy: zigzag

experiment: gaussian_zigzag
episode:
  trials: 100
  start:
    x_range: [100.0, 250.0]
    y_range: [-60.0, 60.0]
sensors:
  fence:
    margin: 2.0
