# @package _global_
# The zigzag policy on the Gaussian plume, with the opt-in geofence. oslkit does not look for
# config files inside plugins: add this folder to Hydra's search path with --config-dir (-cd):
#   python -m oslkit -cd examples/oslkit-example/conf +experiment=gaussian_zigzag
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
