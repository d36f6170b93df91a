# @package _global_
# The paper's real-world setup on the real robot (Sec. 5, Table 6): a Turtlebot3 over ROS with
# the MQ-3 and the WindSonic read by the robot-side node (hardware/README.md), in the arena the
# file hardware.arena describes (hardware/arena.yaml: map, source, five starts, geofence).
# Add it to any arena experiment, or to a policy of your own:
#
#   python -m oslkit +experiment=arena_moth +setup=turtlebot3
#   python -m oslkit +experiment=arena_3shot +setup=turtlebot3 hardware.ros=2
#   python -m oslkit +setup=turtlebot3 policy=moth_alternate hardware.return_to_start=true
#
# Between trials the operator is told which start to put the robot at (Enter when it stands
# there; `a` Enter during a trial aborts it, `q` Enter stops the run), or with
# hardware.return_to_start=true the robot drives there itself. Everything the simulation
# writes is written (trials.csv, steps.csv, …) plus the raw sensor frames (frames/).
defaults:
  - /setup/arena
  - override /plume_source: none
  - override /world: map
  - override /platform: ros
  - override /actuator: turtlebot3
  - override /sensor@sensors.chemical: mq3_ros
  - override /sensor@sensors.anemometer: windsonic_ros
  - _self_

hardware:
  # 1: ROS 1 (Noetic robots; rospy from Debian's packages on the PC), 2: ROS 2 (rclpy wheels)
  ros: 1
  # the arena's layout: a path (relative: the working directory, then the oslkit checkout)
  arena: hardware/arena.yaml
  # drive to the next trial's start (true) rather than ask the operator to carry it there
  return_to_start: false
  # ask the operator to confirm each start (Enter); false trusts that the robot stands there
  prompt: true
  # the operator's keys during a trial: `a` Enter aborts it, `q` Enter stops the run
  operator_keys: true

platform:
  version: ${hardware.ros}
world:
  x_min: ${oslkit.arena:${hardware.arena},x_min}
  x_max: ${oslkit.arena:${hardware.arena},x_max}
  y_min: ${oslkit.arena:${hardware.arena},y_min}
  y_max: ${oslkit.arena:${hardware.arena},y_max}
  source_x: ${oslkit.arena:${hardware.arena},source_x}
  source_y: ${oslkit.arena:${hardware.arena},source_y}
  unit_m: ${oslkit.arena:${hardware.arena},unit_m}
  environment: ${oslkit.arena:${hardware.arena},environment}
actuator:
  return_to_start: ${hardware.return_to_start}
  prompt: ${hardware.prompt}
  operator_keys: ${hardware.operator_keys}
  starts: ${oslkit.arena:${hardware.arena},starts}
episode:
  # one robot: one trial at a time
  batch_size: 1
  geofence_margin_m: ${oslkit.arena:${hardware.arena},geofence_margin_m}
  start:
    mode: fixed
    positions: ${oslkit.arena:${hardware.arena},start_positions}
    heading_deg: ${oslkit.arena:${hardware.arena},start_heading_deg}
