<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 package of oslkit's robot-side sensor node (ament_python: a script, a launch
     file, no messages). Build it in a colcon workspace (hardware/README.md, "ROS 2"). -->
<package format="3">
  <name>oslkit_hardware</name>
  <version>0.1.0</version>
  <description>oslkit's robot-side sensor node: Gill WindSonic and MQ-3 on serial, published as standard messages, with a dead-man on /cmd_vel.</description>
  <maintainer email="oslkit@example.invalid">oslkit</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>turtlebot3_bringup</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
