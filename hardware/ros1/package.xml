<?xml version="1.0"?>
<!-- A package only so that roslaunch/rosrun find the node: no messages, nothing to build.
     Put this folder on ROS_PACKAGE_PATH, or link it into a catkin workspace (hardware/README.md). -->
<package format="2">
  <name>oslkit_hardware</name>
  <version>0.1.0</version>
  <description>oslkit's robot-side sensor node: Gill WindSonic and MQ-3 on serial, published as standard messages, with a dead-man on /cmd_vel.</description>
  <maintainer email="oslkit@example.invalid">oslkit</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>turtlebot3_bringup</exec_depend>
</package>
