"""oslkit's robot-side sensor node (ROS 2), optionally next to the stock Turtlebot3 bringup.

    ros2 launch oslkit_hardware oslkit_sensors.launch.py                  # + turtlebot3_bringup
    ros2 launch oslkit_hardware oslkit_sensors.launch.py bringup:=false   # the node alone
    ros2 launch oslkit_sensors.launch.py bringup:=false                   # from this folder

Every parameter of the node is a launch argument of the same name (defaults: the node's own,
hardware/README.md); ``protocols_dir`` points the node at a copy of oslkit's protocols folder
when it does not run from a checkout (``OSLKIT_PROTOCOLS_DIR``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

#: (parameter, default, type, description): the node's parameters, as launch arguments
PARAMETERS = (
    ("windsonic_port", "/dev/oslkit-windsonic", str, "empty: do not read the WindSonic"),
    ("windsonic_baud", "9600", int, ""),
    ("mq3_port", "/dev/oslkit-mq3", str, "empty: do not read the MQ-3"),
    ("mq3_baud", "115200", int, ""),
    ("wind_topic", "/oslkit/wind", str, ""),
    ("gas_topic", "/oslkit/gas", str, ""),
    ("wind_frame_id", "windsonic_link", str, ""),
    ("gas_frame_id", "mq3_link", str, ""),
    ("diagnostics_topic", "/diagnostics", str, ""),
    ("diagnostics_period_s", "1.0", float, ""),
    ("reopen_period_s", "1.0", float, ""),
    ("cmd_topic", "/cmd_vel", str, "velocity commands: each moving one re-arms the dead-man"),
    ("base_cmd_topic", "/cmd_vel", str, "where the dead-man's zero Twist goes"),
    ("deadman_timeout_s", "0.5", float, "zero Twist after this long without a command"),
)


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument("bringup", default_value="true",
                              description="also start turtlebot3_bringup's robot.launch.py"),
        DeclareLaunchArgument("protocols_dir", default_value="",
                              description="oslkit's plugins/turtlebot3/protocols folder (a copy); "
                                          "empty: next to the node or its checkout"),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
    ]
    arguments += [DeclareLaunchArgument(name, default_value=default, description=doc)
                  for name, default, _, doc in PARAMETERS]
    bringup = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(PathJoinSubstitution(
            [FindPackageShare("turtlebot3_bringup"), "launch", "robot.launch.py"])),
        condition=IfCondition(LaunchConfiguration("bringup")))
    parameters = {name: ParameterValue(LaunchConfiguration(name), value_type=kind)
                  for name, _, kind, _ in PARAMETERS}
    parameters["use_sim_time"] = ParameterValue(LaunchConfiguration("use_sim_time"),
                                                value_type=bool)
    node = Node(package="oslkit_hardware", executable="oslkit_sensor_node",
                name="oslkit_sensors", output="screen", respawn=True, respawn_delay=2.0,
                parameters=[parameters],
                additional_env={"OSLKIT_PROTOCOLS_DIR": LaunchConfiguration("protocols_dir")})
    return LaunchDescription([*arguments, bringup, node])
