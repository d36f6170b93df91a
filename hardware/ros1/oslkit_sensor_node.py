#!/usr/bin/env python3
"""oslkit's robot-side sensor node (ROS 1): the WindSonic and the MQ-3 reader on serial ports,
published as standard ROS messages, and a dead-man on the base's velocity command.

Runs on the robot's own Python (3.8 on Ubuntu 20.04 + ROS Noetic) with rospy, the standard
message packages and pyserial only (``vermin`` checks the version in the tests). It imports the
device parsers from oslkit's ``plugins/turtlebot3/protocols/`` folder, loaded as a top-level
package of its own (:func:`load_protocols`), so neither oslkit nor numpy is needed here.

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
  came for ``~deadman_timeout_s`` (wall time) after one did, publishes a zero Twist on
  ``~base_cmd_topic`` (``/cmd_vel``), because the Turtlebot3's base keeps its last velocity.
  Its own zero Twists do not count as commands.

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
import threading
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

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


class DeviceReader(threading.Thread):
    """Reads one serial device, feeds its parser and hands every valid frame to ``on_frame``.

    A port that cannot be opened, or fails while read, is closed, logged and reopened every
    ``reopen_period_s`` until :meth:`stop`.
    """

    def __init__(self, device: str, port: str, baudrate: int, parser: Any,
                 on_frame: Callable[[Any], None], reopen_period_s: float) -> None:
        super().__init__(name="oslkit-%s-reader" % device, daemon=True)
        self.device, self.port, self.baudrate = device, port, baudrate
        self.parser, self.on_frame = parser, on_frame
        self.reopen_period_s = reopen_period_s
        self.lock = threading.Lock()
        self.port_open = False
        self.port_error = ""
        self.reopens = 0
        self.last_frame_wall = None  # type: Optional[float]
        self._stop_event = threading.Event()
        self._serial = None  # type: Any

    def run(self) -> None:
        import serial  # pyserial: on the robot, apt-get install python3-serial

        while not self._stop_event.is_set():
            try:
                self._serial = serial.serial_for_url(self.port, baudrate=self.baudrate,
                                                     timeout=0.2)
            except (serial.SerialException, OSError, ValueError) as exc:
                self._failed("cannot open %s: %s" % (self.port, exc))
                continue
            self.port_open, self.port_error = True, ""
            log.info("%s: reading %s at %d baud", self.device, self.port, self.baudrate)
            try:
                self._read(self._serial)
            except Exception as exc:  # pyserial raises SerialException, OSError, TypeError…
                if not self._stop_event.is_set():
                    self._failed("%s failed: %s" % (self.port, exc))
            finally:
                self.port_open = False
                try:
                    self._serial.close()
                except Exception:  # a vanished port may fail to close; nothing is left to do
                    pass

    def _read(self, ser: Any) -> None:
        while not self._stop_event.is_set():
            data = ser.read(max(1, ser.in_waiting))
            if not data:
                continue
            with self.lock:
                frames = self.parser.feed(data)
            for frame in frames:
                self.last_frame_wall = time.monotonic()
                self.on_frame(frame)

    def _failed(self, why: str) -> None:
        if why != self.port_error:
            log.error("%s: %s; retrying every %g s", self.device, why, self.reopen_period_s)
        self.port_error = why
        self.reopens += 1
        self._stop_event.wait(self.reopen_period_s)

    def stop(self) -> None:
        self._stop_event.set()
        ser = self._serial
        if ser is not None:
            try:
                ser.cancel_read()
            except Exception:  # not every port type can cancel a read; the timeout ends it
                pass
        self.join(timeout=5.0)

    def counters(self) -> Dict[str, int]:
        with self.lock:
            return self.parser.stats.as_dict()


class DeadMan:
    """Publishes a zero Twist when no command came for ``timeout_s`` after one did.

    Armed by each command from another node; fires once per silence (the base then stands
    still and keeps standing), and is armed again by the next command.
    """

    def __init__(self, timeout_s: float, publish_zero: Callable[[], None]) -> None:
        self.timeout_s, self.publish_zero = timeout_s, publish_zero
        self.last_command = None  # type: Optional[float]
        self.fired = 0
        self._lock = threading.Lock()

    def command(self) -> None:
        with self._lock:
            self.last_command = time.monotonic()

    def poll(self) -> None:
        with self._lock:
            last = self.last_command
            if last is None or time.monotonic() - last < self.timeout_s:
                return
            self.last_command = None
        self.fired += 1
        log.warning("dead-man: no velocity command for %.2f s: zero Twist to the base",
                      self.timeout_s)
        self.publish_zero()


class SensorNode:
    """The node: parameters, publishers, the two readers, the dead-man and the diagnostics."""

    def __init__(self, rospy: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401 (fail early if missing)
        from geometry_msgs.msg import Twist, Vector3Stamped

        self.rospy = rospy
        protocols = load_protocols()
        wind_vector = importlib.import_module(PROTOCOLS_PACKAGE + ".wind_vector")
        self._vector = wind_vector.vector_from_reading
        p = self.param
        self.wind_frame_id = p("wind_frame_id", "windsonic_link")
        self.gas_frame_id = p("gas_frame_id", "mq3_link")
        self.deadman_timeout_s = float(p("deadman_timeout_s", 0.5))
        self.diagnostics_period_s = float(p("diagnostics_period_s", 1.0))
        reopen_s = float(p("reopen_period_s", 1.0))
        if self.deadman_timeout_s <= 0 or self.diagnostics_period_s <= 0 or reopen_s <= 0:
            raise ValueError("deadman_timeout_s, diagnostics_period_s and reopen_period_s must "
                             "be > 0 s")
        self.Vector3Stamped, self.Twist = Vector3Stamped, Twist
        self.wind_pub = rospy.Publisher(p("wind_topic", "/oslkit/wind"), Vector3Stamped,
                                        queue_size=10)
        self.gas_pub = rospy.Publisher(p("gas_topic", "/oslkit/gas"), Vector3Stamped,
                                       queue_size=10)
        self.diag_pub = rospy.Publisher(p("diagnostics_topic", "/diagnostics"),
                                        DiagnosticArray, queue_size=10)
        self.base_pub = rospy.Publisher(p("base_cmd_topic", "/cmd_vel"), Twist, queue_size=1)
        self.deadman = DeadMan(self.deadman_timeout_s, lambda: self.base_pub.publish(Twist()))
        rospy.Subscriber(p("cmd_topic", "/cmd_vel"), Twist, self._on_command)
        self.readers = []  # type: List[DeviceReader]
        devices = [("WindSonic", "windsonic", "/dev/oslkit-windsonic", 9600,
                    protocols.WindSonicParser, self._on_wind),
                   ("MQ-3", "mq3", "/dev/oslkit-mq3", 115200, protocols.MQ3Parser, self._on_gas)]
        for device, key, port, baud, parser, on_frame in devices:
            port = p(key + "_port", port)
            if not port:
                log.info("%s: ~%s_port is empty: not read", device, key)
                continue
            self.readers.append(DeviceReader(device, port, int(p(key + "_baud", baud)),
                                             parser(), on_frame, reopen_s))

    def param(self, name: str, default: Any) -> Any:
        return self.rospy.get_param("~" + name, default)

    # ------------------------------------------------------------------ frames → topics
    def _stamped(self, frame_id: str, x: float, y: float) -> Any:
        msg = self.Vector3Stamped()
        msg.header.stamp = self.rospy.Time.now()
        msg.header.frame_id = frame_id
        msg.vector.x, msg.vector.y, msg.vector.z = x, y, 0.0
        return msg

    def _on_wind(self, frame: Any) -> None:
        x, y = self._vector(frame.speed_mps, frame.direction_deg)
        self.wind_pub.publish(self._stamped(self.wind_frame_id, x, y))

    def _on_gas(self, frame: Any) -> None:
        self.gas_pub.publish(self._stamped(self.gas_frame_id, float(frame.adc_counts),
                                           float(frame.seq)))

    # ------------------------------------------------------------------ dead-man
    def _on_command(self, msg: Any) -> None:
        caller = getattr(msg, "_connection_header", {}).get("callerid")
        if caller != self.rospy.get_name():  # our own zero Twist is not a command
            self.deadman.command()

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> Any:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        array = DiagnosticArray()
        array.header.stamp = self.rospy.Time.now()
        now = time.monotonic()
        for reader in self.readers:
            status = DiagnosticStatus()
            status.name = "oslkit: %s" % reader.device
            status.hardware_id = reader.port
            counters = reader.counters()
            age = None if reader.last_frame_wall is None else now - reader.last_frame_wall
            if not reader.port_open:
                status.level, status.message = DiagnosticStatus.ERROR, \
                    reader.port_error or "port not open"
            elif age is None or age > 5.0:
                status.level, status.message = DiagnosticStatus.WARN, "no valid frame"
            else:
                status.level, status.message = DiagnosticStatus.OK, "OK"
            values = dict(counters, port_open=int(reader.port_open), reopens=reader.reopens)
            values["last_frame_age_s"] = "" if age is None else "%.3f" % age
            status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
            array.status.append(status)
        status = DiagnosticStatus(name="oslkit: dead-man", hardware_id="base",
                                  level=DiagnosticStatus.OK, message="OK")
        status.values = [KeyValue(key="timeout_s", value="%g" % self.deadman_timeout_s),
                         KeyValue(key="fired", value=str(self.deadman.fired))]
        array.status.append(status)
        return array

    # ------------------------------------------------------------------ run
    def spin(self) -> None:
        for reader in self.readers:
            reader.start()
        next_diag = time.monotonic()
        try:
            while not self.rospy.is_shutdown():
                self.deadman.poll()
                if time.monotonic() >= next_diag:
                    self.diag_pub.publish(self.diagnostics())
                    next_diag += self.diagnostics_period_s
                time.sleep(0.01)
        finally:
            for reader in self.readers:
                reader.stop()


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
