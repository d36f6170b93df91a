"""The robot-side sensor node's logic, whichever ROS runs it.

``hardware/ros1/oslkit_sensor_node.py`` (rospy) and ``hardware/ros2/oslkit_sensor_node.py``
(rclpy) are thin front-ends over :class:`SensorNodeCore`: they read the parameters
(:data:`PARAMETERS`, the same names on both), make the publishers and the subscription, and
turn what the core hands them into messages. The core reads the two serial devices
(:class:`DeviceReader`, one thread each), validates every frame with this package's parsers,
hands the good ones on (the wind as the air's velocity vector in the sensor's frame), runs
the dead-man on the base's velocity command (:class:`DeadMan`) and builds the diagnostics
(:class:`Status`, one per device and one for the dead-man).

Like the rest of this package it runs on the robot's own Python (3.8 on Noetic, 3.10 on
Humble, 3.12 on Jazzy) with the standard library only: the front-end passes pyserial in.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

from .mq3 import MQ3Parser
from .wind_vector import vector_from_reading
from .windsonic import WindSonicParser

__all__ = ["DeadMan", "DeviceReader", "PARAMETERS", "SensorNodeCore", "Status"]

#: the node's parameters and their defaults, in the order the README lists them (ROS 1:
#: private ``~name``; ROS 2: declared on the node)
PARAMETERS: Tuple[Tuple[str, Any], ...] = (
    ("windsonic_port", "/dev/oslkit-windsonic"),  # empty: the WindSonic is not read
    ("windsonic_baud", 9600),
    ("mq3_port", "/dev/oslkit-mq3"),              # empty: the MQ-3 is not read
    ("mq3_baud", 115200),
    ("wind_topic", "/oslkit/wind"),
    ("gas_topic", "/oslkit/gas"),
    ("wind_frame_id", "windsonic_link"),
    ("gas_frame_id", "mq3_link"),
    ("diagnostics_topic", "/diagnostics"),
    ("diagnostics_period_s", 1.0),
    ("reopen_period_s", 1.0),
    ("cmd_topic", "/cmd_vel"),
    ("base_cmd_topic", "/cmd_vel"),
    ("deadman_timeout_s", 0.5),
)
DEFAULTS: Dict[str, Any] = dict(PARAMETERS)

#: diagnostic levels (the front-ends map them to DiagnosticStatus.OK, WARN, ERROR)
OK, WARN, ERROR = "OK", "WARN", "ERROR"

#: a device without a valid frame for this long is reported WARN
STALE_FRAME_S = 5.0


class DeviceReader(threading.Thread):
    """Reads one serial device, feeds its parser and hands every valid frame to ``on_frame``.

    A port that cannot be opened, or fails while read, is closed, logged and reopened every
    ``reopen_period_s`` until :meth:`stop`. ``serial`` is pyserial's module (the front-end
    imports it).
    """

    def __init__(self, device: str, port: str, baudrate: int, parser: Any,
                 on_frame: Callable[[Any], None], reopen_period_s: float, serial: Any,
                 log: logging.Logger) -> None:
        super().__init__(name="oslkit-%s-reader" % device, daemon=True)
        self.device, self.port, self.baudrate = device, port, baudrate
        self.parser, self.on_frame = parser, on_frame
        self.reopen_period_s = reopen_period_s
        self.serial, self.log = serial, log
        self.lock = threading.Lock()
        self.port_open = False
        self.port_error = ""
        self.reopens = 0
        self.last_frame_wall: Optional[float] = None
        self._stop_event = threading.Event()
        self._serial: Any = None

    def run(self) -> None:
        serial = self.serial
        while not self._stop_event.is_set():
            try:
                self._serial = serial.serial_for_url(self.port, baudrate=self.baudrate,
                                                     timeout=0.2)
            except (serial.SerialException, OSError, ValueError) as exc:
                self._failed("cannot open %s: %s" % (self.port, exc))
                continue
            self.port_open, self.port_error = True, ""
            self.log.info("%s: reading %s at %d baud", self.device, self.port, self.baudrate)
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
            self.log.error("%s: %s; retrying every %g s", self.device, why, self.reopen_period_s)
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
    """Publishes a zero Twist when no command came for ``timeout_s`` after a moving one.

    Armed by each command that moves the base; a zero command (its own, or another node's
    stop) disarms it, since the base then stands still already. It fires once per silence
    (wall time, so a stopped ``/clock`` cannot disarm it), and is armed again by the next
    moving command.
    """

    def __init__(self, timeout_s: float, publish_zero: Callable[[], None],
                 log: logging.Logger) -> None:
        self.timeout_s, self.publish_zero, self.log = timeout_s, publish_zero, log
        self.last_command: Optional[float] = None
        self.fired = 0
        self._lock = threading.Lock()

    def command(self, moving: bool = True) -> None:
        with self._lock:
            self.last_command = time.monotonic() if moving else None

    def poll(self) -> None:
        with self._lock:
            last = self.last_command
            if last is None or time.monotonic() - last < self.timeout_s:
                return
            self.last_command = None
        self.fired += 1
        self.log.warning("dead-man: no velocity command for %.2f s: zero Twist to the base",
                         self.timeout_s)
        self.publish_zero()


class Status:
    """One diagnostic status: what the front-end turns into a ``DiagnosticStatus``."""

    def __init__(self, name: str, hardware_id: str, level: str, message: str,
                 values: List[Tuple[str, str]]) -> None:
        self.name, self.hardware_id, self.level = name, hardware_id, level
        self.message, self.values = message, values


def is_moving(twist: Any) -> bool:
    """Whether a ``geometry_msgs/Twist`` asks the base to move."""
    return any(v != 0.0 for v in (twist.linear.x, twist.linear.y, twist.linear.z,
                                  twist.angular.x, twist.angular.y, twist.angular.z))


class SensorNodeCore:
    """The node without its ROS: readers, dead-man and diagnostics.

    Args:
        params: every name of :data:`PARAMETERS` → its value (strings are converted).
        serial: pyserial's module.
        on_wind: ``on_wind(x, y)``: the air's velocity (m/s) in the WindSonic's frame (REP 103:
            x toward its North mark, y to the mark's left; NaN when calm).
        on_gas: ``on_gas(adc_counts, seq)``.
        stop_base: publishes a zero Twist on the base's command topic.
        log: where the node's messages go.

    Raises:
        ValueError: a period or timeout that is not > 0.
    """

    def __init__(self, params: Dict[str, Any], serial: Any,
                 on_wind: Callable[[float, float], None], on_gas: Callable[[float, float], None],
                 stop_base: Callable[[], None], log: logging.Logger) -> None:
        self.params = dict(DEFAULTS, **params)
        p = self.params
        self.log = log
        self.deadman_timeout_s = float(p["deadman_timeout_s"])
        self.diagnostics_period_s = float(p["diagnostics_period_s"])
        reopen_s = float(p["reopen_period_s"])
        if self.deadman_timeout_s <= 0 or self.diagnostics_period_s <= 0 or reopen_s <= 0:
            raise ValueError("deadman_timeout_s, diagnostics_period_s and reopen_period_s must "
                             "be > 0 s")
        self._on_wind, self._on_gas = on_wind, on_gas
        self.deadman = DeadMan(self.deadman_timeout_s, stop_base, log)
        self.readers: List[DeviceReader] = []
        devices = [("WindSonic", "windsonic", WindSonicParser, self._wind),
                   ("MQ-3", "mq3", MQ3Parser, self._gas)]
        for device, key, parser, on_frame in devices:
            port = str(p[key + "_port"] or "")
            if not port:
                log.info("%s: %s_port is empty: not read", device, key)
                continue
            self.readers.append(DeviceReader(device, port, int(p[key + "_baud"]), parser(),
                                             on_frame, reopen_s, serial, log))

    # ------------------------------------------------------------------ frames
    def _wind(self, frame: Any) -> None:
        x, y = vector_from_reading(frame.speed_mps, frame.direction_deg)
        self._on_wind(x, y)

    def _gas(self, frame: Any) -> None:
        self._on_gas(float(frame.adc_counts), float(frame.seq))

    # ------------------------------------------------------------------ dead-man
    def command(self, twist: Any) -> None:
        """A velocity command seen on the command topic (a moving one arms the dead-man)."""
        self.deadman.command(is_moving(twist))

    # ------------------------------------------------------------------ diagnostics
    def statuses(self) -> List[Status]:
        """One status per device read, and one for the dead-man."""
        out: List[Status] = []
        now = time.monotonic()
        for reader in self.readers:
            counters = reader.counters()
            age = None if reader.last_frame_wall is None else now - reader.last_frame_wall
            if not reader.port_open:
                level, message = ERROR, reader.port_error or "port not open"
            elif age is None or age > STALE_FRAME_S:
                level, message = WARN, "no valid frame"
            else:
                level, message = OK, "OK"
            values = dict(counters, port_open=int(reader.port_open), reopens=reader.reopens)
            values["last_frame_age_s"] = "" if age is None else "%.3f" % age
            out.append(Status("oslkit: %s" % reader.device, reader.port, level, message,
                              [(k, str(v)) for k, v in values.items()]))
        out.append(Status("oslkit: dead-man", "base", OK, "OK",
                          [("timeout_s", "%g" % self.deadman_timeout_s),
                           ("fired", str(self.deadman.fired))]))
        return out

    # ------------------------------------------------------------------ run
    def run(self, running: Callable[[], bool],
            publish_diagnostics: Callable[[List[Status]], None]) -> None:
        """Start the readers, then poll the dead-man and publish diagnostics every
        ``diagnostics_period_s`` while ``running()``; the readers are stopped on the way out."""
        for reader in self.readers:
            reader.start()
        next_diag = time.monotonic()
        try:
            while running():
                self.deadman.poll()
                if time.monotonic() >= next_diag:
                    publish_diagnostics(self.statuses())
                    next_diag += self.diagnostics_period_s
                time.sleep(0.01)
        finally:
            for reader in self.readers:
                reader.stop()
