# platform=ros2: the ROS platform on ROS 2 (rclpy), the same as `platform=ros platform.version=2`.
# Its settings (ros_domain_id, localhost_only, use_sim_time, qos_*): docs/ros.md.
defaults:
  - ros
  - _self_

version: 2
