#!/usr/bin/env python3
"""oslkit's robot-side sensor node (ROS 1): the WindSonic and the MQ-3 reader on serial ports,
published as standard ROS messages, and a dead-man on the base's velocity command.

Runs on the robot's own Python (3.8 on Ubuntu 20.04 + ROS Noetic) with rospy, the standard
message packages and pyserial only (``vermin`` checks the version in the tests). It imports the
device parsers and the node's logic (``sensor_node.SensorNodeCore``: the readers, the
dead-man, the diagnostics, shared with the ROS 2 node ``hardware/ros2/oslkit_sensor_node.py``)
from oslkit's ``plugins/turtlebot3/protocols/`` folder, loaded as a top-level package of its
own (:func:`load_protocols`), so neither oslkit nor numpy is needed here. This file is the
ROS 1 front-end: parameters, topics, messages.

Topics (names, frame ids and everything else are private parameters, ``~name``; see
hardware/README.md):

* ``~wind_topic`` (``/oslkit/wind``), ``geometry_msgs/Vector3Stamped``: the air's velocity in the
  WindSonic's frame (REP 103: x toward its North mark, y to the mark's left, z up = 0), m/s,
  stamped when the frame's last byte arrived; x and y are NaN when the instrument leaves the
  direction blank (calm, below 0.05 m/s);
* ``~gas_topic`` (``/oslkit/gas``), ``geometry_msgs/Vector3Stamped``: the MQ-3 reading: x = ADC
  counts, y = the reader's sequence number, z = 0;
* ``~diagnostics_topic`` (``/diagnostics``), ``diagnostic_msgs/DiagnosticArray``: one status per
  device every ``~diagnostics_period_s``: valid frames, drops by reason, sequence gaps, port
  state, age of the last frame;
* dead-man: subscribes ``~cmd_topic`` (``/cmd_vel``, ``geometry_msgs/Twist``); when no command
  came for ``~deadman_timeout_s`` (wall time) after a moving one, publishes a zero Twist on
  ``~base_cmd_topic`` (``/cmd_vel``), because the Turtlebot3's base keeps its last velocity.
  A zero Twist (its own, or another node's stop) disarms it.

Every frame is validated by its parser: a bad checksum, a cut-short frame, garbage, a
malformed field, a non-zero status or a device error is counted and dropped, never published.
A port that cannot be opened or disappears is logged and retried every ``~reopen_period_s``.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import sys
from pathlib import Path
from typing import Any, List

#: the name the protocols folder is loaded under (a top-level package, not oslkit's)
PROTOCOLS_PACKAGE = "oslkit_protocols"
#: an environment variable naming the protocols folder (a copy on the robot)
PROTOCOLS_ENV = "OSLKIT_PROTOCOLS_DIR"

#: rospy sends the ``rosout`` logger's records to the node's log and /rosout
log = logging.getLogger("rosout")


def _protocol_folders() -> List[Path]:
    """Where the protocols folder may be, in order: ``$OSLKIT_PROTOCOLS_DIR``, a
    ``protocols`` folder next to this script (a copy), the repository checkout this script
    is in (``plugins/turtlebot3/protocols``)."""
    here = Path(__file__).resolve().parent
    folders = [Path(p) for p in [os.environ.get(PROTOCOLS_ENV, "")] if p]
    folders += [here / "protocols", here.parent.parent / "plugins" / "turtlebot3" / "protocols"]
    return folders


def load_protocols() -> Any:
    """oslkit's device parsers as the top-level package ``oslkit_protocols``.

    Importing ``oslkit_plugins.turtlebot3.protocols`` would first run
    ``oslkit_plugins/turtlebot3/__init__.py``, which needs oslkit and numpy; the protocols
    folder itself uses only the standard library and relative imports, so it is loaded on its
    own from its ``__init__.py``.
    """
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
                      "oslkit checkout, copy plugins/turtlebot3/protocols next to it, or set %s"
                      % (tried, PROTOCOLS_ENV))


class SensorNode:
    """The ROS 1 front-end: parameters, publishers and the subscription around the core."""

    def __init__(self, rospy: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401 (fail early if missing)
        from geometry_msgs.msg import Twist, Vector3Stamped
        import serial  # pyserial: on the robot, apt-get install python3-serial

        self.rospy = rospy
        load_protocols()
        self.core_module = importlib.import_module(PROTOCOLS_PACKAGE + ".sensor_node")
        p = self.param
        params = {
            "windsonic_port": p("windsonic_port"), "windsonic_baud": p("windsonic_baud"),
            "mq3_port": p("mq3_port"), "mq3_baud": p("mq3_baud"),
            "wind_topic": p("wind_topic"), "gas_topic": p("gas_topic"),
            "wind_frame_id": p("wind_frame_id"), "gas_frame_id": p("gas_frame_id"),
            "diagnostics_topic": p("diagnostics_topic"),
            "diagnostics_period_s": p("diagnostics_period_s"),
            "reopen_period_s": p("reopen_period_s"),
            "cmd_topic": p("cmd_topic"), "base_cmd_topic": p("base_cmd_topic"),
            "deadman_timeout_s": p("deadman_timeout_s"),
        }
        self.wind_frame_id, self.gas_frame_id = params["wind_frame_id"], params["gas_frame_id"]
        self.Vector3Stamped, self.Twist = Vector3Stamped, Twist
        self.wind_pub = rospy.Publisher(params["wind_topic"], Vector3Stamped, queue_size=10)
        self.gas_pub = rospy.Publisher(params["gas_topic"], Vector3Stamped, queue_size=10)
        self.diag_pub = rospy.Publisher(params["diagnostics_topic"], DiagnosticArray,
                                        queue_size=10)
        self.base_pub = rospy.Publisher(params["base_cmd_topic"], Twist, queue_size=1)
        self.core = self.core_module.SensorNodeCore(
            params, serial, on_wind=self._on_wind, on_gas=self._on_gas,
            stop_base=lambda: self.base_pub.publish(Twist()), log=log)
        self.deadman = self.core.deadman
        self.readers = self.core.readers
        rospy.Subscriber(params["cmd_topic"], Twist, self.core.command)

    def param(self, name: str) -> Any:
        """The private parameter ``~name``, else its default (the core's table)."""
        return self.rospy.get_param("~" + name, self.core_module.DEFAULTS[name])

    # ------------------------------------------------------------------ frames → topics
    def _stamped(self, frame_id: str, x: float, y: float) -> Any:
        msg = self.Vector3Stamped()
        msg.header.stamp = self.rospy.Time.now()
        msg.header.frame_id = frame_id
        msg.vector.x, msg.vector.y, msg.vector.z = x, y, 0.0
        return msg

    def _on_wind(self, x: float, y: float) -> None:
        self.wind_pub.publish(self._stamped(self.wind_frame_id, x, y))

    def _on_gas(self, counts: float, seq: float) -> None:
        self.gas_pub.publish(self._stamped(self.gas_frame_id, counts, seq))

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self, statuses: List[Any]) -> Any:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        array = DiagnosticArray()
        array.header.stamp = self.rospy.Time.now()
        for s in statuses:
            status = DiagnosticStatus(name=s.name, hardware_id=s.hardware_id,
                                      level=getattr(DiagnosticStatus, s.level), message=s.message)
            status.values = [KeyValue(key=k, value=v) for k, v in s.values]
            array.status.append(status)
        return array

    # ------------------------------------------------------------------ run
    def spin(self) -> None:
        self.core.run(lambda: not self.rospy.is_shutdown(),
                      lambda statuses: self.diag_pub.publish(self.diagnostics(statuses)))


def main() -> int:
    import rospy

    rospy.init_node("oslkit_sensors")
    try:
        node = SensorNode(rospy)
    except (ImportError, ValueError) as exc:
        rospy.logfatal("oslkit_sensors: %s", exc)
        return 2
    node.spin()
    return 0


if __name__ == "__main__":
    sys.exit(main())
