"""The paper's robot in one room: a Turtlebot3 with an MQ-3 gas sensor and a Gill WindSonic.

Its simulated models live here — the ``unicycle`` actuator (a heading controller turning at
≤ 0.3 rad/s, arcs integrated in sub-steps) and the ``mq3`` and ``windsonic`` sensor models (ADC,
baseline, response lag, noise, calm threshold, apparent wind) — next to what talks to the real
devices, so the simulated and the real robot share their maths:

* :mod:`.unicycle`: the actuator model and its heading controller;
* :mod:`.sensor_models`: the simulated MQ-3 and WindSonic;
* :mod:`.frames`: the maths both the models and the real sensors use (sensor ↔ arena frame,
  apparent wind, counts → concentration);
* :mod:`.protocols`: the devices' serial protocols (standard library only, Python ≥ 3.8: shared
  with the robot-side node);
* :mod:`.serial_sensors`: ``mq3_serial`` and ``windsonic_serial``, the real sensors on serial
  ports (bench mode), over :mod:`.serial_link`;
* :mod:`.ros`: the ROS 1 and ROS 2 transports and the ``ros`` platform (rospy or rclpy imported
  when it is built);
* :mod:`.ros_sensors`, :mod:`.ros_actuator`: ``mq3_ros``, ``windsonic_ros`` and the real
  ``turtlebot3`` over ROS 1 or ROS 2 (:mod:`.ros`), with :mod:`.operator` (the operator's
  prompts and keys) and :mod:`.arena_file` (the arena layout ``+setup=turtlebot3`` reads);
  :mod:`.frame_log` writes the raw frames;
* :mod:`.cli`: ``python -m oslkit hardware …`` (``check``, ``calibrate-mq3``, ``log``); the MQ-3
  calibration file is :mod:`.calibration`.

The arena it drives in is ``+setup=arena`` (``conf/setup/arena.yaml``, docs/arena.md); the
hardware (sketch, udev rules, wiring) is in ``hardware/`` and docs/hardware.md.
"""

from __future__ import annotations

from oslkit import hookimpl

from .arena_file import register_resolver
from .ros.platform import Ros1Platform
from .ros_actuator import Turtlebot3Actuator
from .ros_sensors import MQ3RosSensor, WindSonicRosSensor
from .sensor_models import MQ3Sensor, WindSonicAnemometer
from .serial_sensors import MQ3SerialSensor, WindSonicSerialSensor
from .unicycle import UnicycleActuator

__all__ = ["MQ3RosSensor", "MQ3Sensor", "MQ3SerialSensor", "Ros1Platform", "Turtlebot3Actuator",
           "UnicycleActuator", "WindSonicAnemometer", "WindSonicRosSensor",
           "WindSonicSerialSensor"]


register_resolver()  # ${oslkit.arena:…} in conf/setup/turtlebot3.yaml


@hookimpl
def register_actuators(register):
    register("unicycle", UnicycleActuator)
    register("turtlebot3", Turtlebot3Actuator)


@hookimpl
def register_sensors(register):
    register("mq3", MQ3Sensor)
    register("windsonic", WindSonicAnemometer)
    register("mq3_serial", MQ3SerialSensor)
    register("windsonic_serial", WindSonicSerialSensor)
    register("mq3_ros", MQ3RosSensor)
    register("windsonic_ros", WindSonicRosSensor)


@hookimpl
def register_platforms(register):
    from .ros.platform import RosPlatform

    # `ros`: either ROS (platform.version 1 or 2; `platform=ros2` is conf/platform/ros2.yaml);
    # `ros1`: ROS 1's settings only. Imports no ROS module (docs/ros.md)
    register("ros", RosPlatform)
    register("ros1", Ros1Platform)


def _hardware_command(argv: list[str]) -> int:
    from .cli import main  # argparse and pyserial only when the command runs

    return main(argv)


@hookimpl
def register_commands(register):
    register("hardware", _hardware_command,
             "the robot: pre-flight check (topics, clock, devices), calibrate the MQ-3, "
             "log readings")
