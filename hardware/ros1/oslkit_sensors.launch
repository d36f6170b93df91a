<?xml version="1.0"?>
<!--
  oslkit's robot-side sensor node, optionally next to the stock Turtlebot3 bringup.

    roslaunch oslkit_hardware oslkit_sensors.launch                   # with turtlebot3_bringup
    roslaunch oslkit_hardware oslkit_sensors.launch bringup:=false    # the node alone

  Topics, parameters and the install steps: hardware/README.md ("ROS 1").
-->
<launch>
  <arg name="bringup" default="true" doc="also start turtlebot3_bringup's turtlebot3_robot.launch"/>
  <arg name="windsonic_port" default="/dev/oslkit-windsonic" doc="empty: do not read the WindSonic"/>
  <arg name="windsonic_baud" default="9600"/>
  <arg name="mq3_port" default="/dev/oslkit-mq3" doc="empty: do not read the MQ-3"/>
  <arg name="mq3_baud" default="115200"/>
  <arg name="deadman_timeout_s" default="0.5" doc="zero Twist after this long without a command"/>
  <arg name="cmd_topic" default="/cmd_vel"/>

  <include if="$(arg bringup)" file="$(find turtlebot3_bringup)/launch/turtlebot3_robot.launch"/>

  <node pkg="oslkit_hardware" type="oslkit_sensor_node.py" name="oslkit_sensors" output="screen"
        required="false" respawn="true" respawn_delay="2">
    <param name="windsonic_port" value="$(arg windsonic_port)"/>
    <param name="windsonic_baud" value="$(arg windsonic_baud)"/>
    <param name="mq3_port" value="$(arg mq3_port)"/>
    <param name="mq3_baud" value="$(arg mq3_baud)"/>
    <param name="wind_topic" value="/oslkit/wind"/>
    <param name="gas_topic" value="/oslkit/gas"/>
    <param name="wind_frame_id" value="windsonic_link"/>
    <param name="gas_frame_id" value="mq3_link"/>
    <param name="diagnostics_topic" value="/diagnostics"/>
    <param name="diagnostics_period_s" value="1.0"/>
    <param name="reopen_period_s" value="1.0"/>
    <param name="cmd_topic" value="$(arg cmd_topic)"/>
    <param name="base_cmd_topic" value="$(arg cmd_topic)"/>
    <param name="deadman_timeout_s" value="$(arg deadman_timeout_s)"/>
  </node>
</launch>
