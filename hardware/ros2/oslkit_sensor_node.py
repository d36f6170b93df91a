#!/usr/bin/env python3
"""oslkit's robot-side sensor node (ROS 2: Humble, Jazzy): the WindSonic and the MQ-3 reader on
serial ports, published as standard ROS messages, and a dead-man on the base's velocity command.

The ROS 2 front-end of the same node as ``hardware/ros1/oslkit_sensor_node.py``: the readers,
the frame validation, the dead-man and the diagnostics are ``sensor_node.SensorNodeCore`` in
oslkit's ``plugins/turtlebot3/protocols/`` folder, loaded as a top-level package of its own
(:func:`load_protocols`, so neither oslkit nor numpy is needed here); this file declares the
parameters, makes the topics and turns what the core hands it into messages. Runs on the
robot's own Python (3.10 on Humble, 3.12 on Jazzy; the code stays 3.8-compatible, checked by
``vermin``) with rclpy, the standard message packages and pyserial only.

Parameters (declared on the node, the same names as ROS 1's private parameters; any type a
launch file or ``--ros-args -p name:=value`` gives is converted): ``windsonic_port``,
``windsonic_baud``, ``mq3_port``, ``mq3_baud``, ``wind_topic``, ``gas_topic``,
``wind_frame_id``, ``gas_frame_id``, ``diagnostics_topic``, ``diagnostics_period_s``,
``reopen_period_s``, ``cmd_topic``, ``base_cmd_topic``, ``deadman_timeout_s`` (defaults and
meaning: hardware/README.md), and ROS 2's own ``use_sim_time`` for the stamps.

Topics and QoS: ``wind_topic``, ``gas_topic`` (``geometry_msgs/Vector3Stamped``) and
``diagnostics_topic`` (``diagnostic_msgs/DiagnosticArray``) are published reliable, depth 10
(a reliable or a best-effort subscriber both match); the zero Twist on ``base_cmd_topic``
reliable, depth 1 (what ``turtlebot3_node`` subscribes with); ``cmd_topic`` is subscribed best
effort, which matches every publisher, reliable or not. A moving command arms the dead-man, a
zero one (its own, or another node's stop) disarms it.

    python3 oslkit_sensor_node.py --ros-args -p mq3_port:=/dev/ttyUSB0 -p "windsonic_port:=''"
    ros2 run oslkit_hardware oslkit_sensor_node        # installed with colcon
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any, List, Optional

#: the name the protocols folder is loaded under (a top-level package, not oslkit's)
PROTOCOLS_PACKAGE = "oslkit_protocols"
#: an environment variable naming the protocols folder (a copy on the robot)
PROTOCOLS_ENV = "OSLKIT_PROTOCOLS_DIR"

log = logging.getLogger("oslkit_sensors")


def _protocol_folders() -> List[Path]:
    """Where the protocols folder may be, in order: ``$OSLKIT_PROTOCOLS_DIR``, a
    ``protocols`` folder next to this script (a copy), the repository checkout this script
    is in (``plugins/turtlebot3/protocols``; with ``colcon build --symlink-install`` the
    installed node is this file)."""
    here = Path(__file__).resolve().parent
    folders = [Path(p) for p in [os.environ.get(PROTOCOLS_ENV, "")] if p]
    folders += [here / "protocols", here.parent.parent / "plugins" / "turtlebot3" / "protocols"]
    return folders


def load_protocols() -> Any:
    """oslkit's device parsers and the node's core as the top-level package
    ``oslkit_protocols`` (the same loader as the ROS 1 node's: the one piece the two
    front-ends cannot share, since it finds what they share)."""
    if PROTOCOLS_PACKAGE in sys.modules:
        return sys.modules[PROTOCOLS_PACKAGE]
    for folder in _protocol_folders():
        init = folder / "__init__.py"
        if init.is_file():
            spec = importlib.util.spec_from_file_location(
                PROTOCOLS_PACKAGE, str(init), submodule_search_locations=[str(folder)])
            module = importlib.util.module_from_spec(spec)
            sys.modules[PROTOCOLS_PACKAGE] = module
            spec.loader.exec_module(module)  # type: ignore[union-attr]
            return module
    tried = ", ".join(str(f) for f in _protocol_folders())
    raise ImportError("oslkit's protocols folder was not found (tried %s): run the node from an "
                      "oslkit checkout (colcon build --symlink-install), copy "
                      "plugins/turtlebot3/protocols next to it, or set %s (the launch file's "
                      "protocols_dir)" % (tried, PROTOCOLS_ENV))


class _RclpyHandler(logging.Handler):
    """The core's log records to the node's rclpy logger (and so to /rosout)."""

    def __init__(self, logger: Any) -> None:
        super().__init__()
        self.logger = logger

    def emit(self, record: logging.LogRecord) -> None:
        message = self.format(record)
        if record.levelno >= logging.ERROR:
            self.logger.error(message)
        elif record.levelno >= logging.WARNING:
            self.logger.warning(message)
        elif record.levelno >= logging.INFO:
            self.logger.info(message)
        else:
            self.logger.debug(message)


class SensorNode:
    """The ROS 2 front-end: parameters, publishers and the subscription around the core."""

    def __init__(self, node: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist, Vector3Stamped
        from rcl_interfaces.msg import ParameterDescriptor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        import serial  # pyserial: on the robot, apt-get install python3-serial

        self.node = node
        load_protocols()
        core_module = importlib.import_module(PROTOCOLS_PACKAGE + ".sensor_node")
        params = {}
        for name, default in core_module.PARAMETERS:
            node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))
            params[name] = node.get_parameter(name).value
        self.wind_frame_id = str(params["wind_frame_id"])
        self.gas_frame_id = str(params["gas_frame_id"])
        self.Vector3Stamped, self.Twist = Vector3Stamped, Twist
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.wind_pub = node.create_publisher(Vector3Stamped, str(params["wind_topic"]), reliable)
        self.gas_pub = node.create_publisher(Vector3Stamped, str(params["gas_topic"]), reliable)
        self.diag_pub = node.create_publisher(DiagnosticArray, str(params["diagnostics_topic"]),
                                              reliable)
        self.base_pub = node.create_publisher(
            Twist, str(params["base_cmd_topic"]),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.core = core_module.SensorNodeCore(
            params, serial, on_wind=self._on_wind, on_gas=self._on_gas,
            stop_base=lambda: self.base_pub.publish(Twist()), log=log)
        node.create_subscription(Twist, str(params["cmd_topic"]), self.core.command,
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))

    # ------------------------------------------------------------------ frames → topics
    def _stamped(self, frame_id: str, x: float, y: float) -> Any:
        msg = self.Vector3Stamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = frame_id
        msg.vector.x, msg.vector.y, msg.vector.z = float(x), float(y), 0.0
        return msg

    def _on_wind(self, x: float, y: float) -> None:
        self.wind_pub.publish(self._stamped(self.wind_frame_id, x, y))

    def _on_gas(self, counts: float, seq: float) -> None:
        self.gas_pub.publish(self._stamped(self.gas_frame_id, counts, seq))

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self, statuses: List[Any]) -> Any:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        array = DiagnosticArray()
        array.header.stamp = self.node.get_clock().now().to_msg()
        for s in statuses:
            # ROS 2's level is a byte: the class constants have the right type on both ROS
            status = DiagnosticStatus(name=s.name, hardware_id=s.hardware_id,
                                      level=getattr(DiagnosticStatus, s.level), message=s.message)
            status.values = [KeyValue(key=k, value=v) for k, v in s.values]
            array.status.append(status)
        return array

    def publish_diagnostics(self, statuses: List[Any]) -> None:
        self.diag_pub.publish(self.diagnostics(statuses))


def main(args: Optional[List[str]] = None) -> int:
    import rclpy
    import rclpy.executors
    from rclpy.executors import SingleThreadedExecutor

    # Humble and later; an older rclpy raises RuntimeError when its context shuts down
    shutdown_error = getattr(rclpy.executors, "ExternalShutdownException", RuntimeError)

    rclpy.init(args=args)
    node = rclpy.create_node("oslkit_sensors")
    handler = _RclpyHandler(node.get_logger())
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    try:
        sensor_node = SensorNode(node)
    except (ImportError, ValueError) as exc:
        node.get_logger().fatal("oslkit_sensors: %s" % exc)
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    def spin() -> None:
        try:
            executor.spin()
        except shutdown_error:  # Ctrl-C: rclpy's own handler shut the context down
            pass

    spinner = threading.Thread(target=spin, name="oslkit-ros2-executor", daemon=True)
    spinner.start()
    stop = threading.Event()
    # SIGTERM (ros2 launch, systemd) and Ctrl-C end the loop; the readers close their ports
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        sensor_node.core.run(lambda: not stop.is_set() and rclpy.ok(),
                             sensor_node.publish_diagnostics)
    except KeyboardInterrupt:
        pass
    finally:
        executor.shutdown(timeout_sec=1.0)
        # a spin thread still inside rclpy at exit aborts the process (std::terminate)
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
