# The paper's real-world arena (Sec. 5) as a filament plume: an 8.2 m × 3.3 m floor, a fan at the
# upwind end (x = 0) blowing a near-uniform airflow along +x, and an ethanol source 0.6 m in front
# of it on the centre line. Map units are centimetres: x 0…820, y −165…165. The values and why
# they were chosen are in docs/arena.md.
defaults:
  - filament
  - _self_

x_min: 0.0
x_max: 820.0
y_min: -165.0
y_max: 165.0
source_x: 60.0
source_y: 0.0
unit_m: 0.01
# the setup in words, for the LLM's system prompt ("… the source of an odor plume in …")
environment: an indoor arena, 8.2 m by 3.3 m, with a fan blowing air from behind the odor source
# a household fan a metre or two upwind gives ~0.5–1 m/s over the floor; 0.6 m/s chosen
wind_speed_mps: 0.6
wind_direction_deg: 0.0
# an evaporating ethanol dish: 10 filaments a second into a 0.6 m/s flow are ~6 cm apart at
# the source and break up into patches downstream
release_rate_hz: 10.0
max_filaments: 1000
seed: 0
# the flow's unsteadiness and the filaments' spread: the filament model's literature-based
# values (Farrell et al. 2002, scaled to a room), pinned here so that the arena stays the one
# measured in docs/arena.md if the model's defaults change
meander_std_mps: 0.06
gust_std_mps: 0.05
meander_correlation_s: 4.0
relative_diffusivity_m2ps: 0.002
initial_radius_m: 0.0316
growth_rate_m2ps: 0.001
# the plume fills the 8.2 m arena in ~14 s at 0.6 m/s; start the episodes on a developed plume
warmup_s: 30.0
