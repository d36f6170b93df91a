# The real arena of the paper's robot experiments (Sec. 5, Table 6): what `+setup=turtlebot3`
# reads (hardware.arena=<this file>; copy it and measure your own room). Map units are
# centimetres; the origin is the middle of the fan's wall, +x points downwind (away from the
# fan), +y to the left looking downwind. The simulated twin (`+setup=arena`,
# conf/plume_source/arena.yaml, docs/arena.md) uses the same numbers.
name: the paper's arena (8.2 m x 3.3 m, fan behind an ethanol source)
# the floor the robot may drive on, in map units
x_min: 0.0
x_max: 820.0
y_min: -165.0
y_max: 165.0
unit_m: 0.01
# the ethanol dish (success within episode.success_radius_m of it)
source: [60.0, 0.0]
# the fan: where it stands and where it blows (degrees from +x); documentation for the operator
fan: {position: [0.0, 0.0], blowing_deg: 0.0}
# for the LLM's system prompt ("... the source of an odor plume in <environment>")
environment: an indoor arena, 8.2 m by 3.3 m, with a fan blowing air from behind the odor source
# the five fixed starts, used in turn (trial k starts at starts[k mod 5]); facing the fan
starts:
  - {name: S1, position: [640.0, 0.0]}
  - {name: S2, position: [540.0, 90.0]}
  - {name: S3, position: [540.0, -90.0]}
  - {name: S4, position: [400.0, 60.0]}
  - {name: S5, position: [400.0, -60.0]}
start_heading_deg: 180.0
# the geofence: a robot closer than this to a wall (or heading there within a step) is stopped
# and the trial ends out_of_bounds (a Burger is 0.14 m across; 0.25 m leaves room to brake)
geofence_margin_m: 0.25
