"""The real sensors on serial ports (bench mode, or a robot's PC with the sensors on its USB):
``mq3_serial`` and ``windsonic_serial``.

Each opens its port when the first batch starts (not when the run is checked), reads frames in
a background thread (:class:`.serial_link.SerialLink`) with its device's parser
(:mod:`.protocols`), and returns the **latest valid reading and its age** for every robot of the
batch (one physical sensor: bench and robot runs are batch size 1; a larger batch sees the same
reading). Ages come from the run's clock: the platform's ``now_s()`` when it has one (a robot
platform's clock), else the monotonic wall clock. A reading older than ``max_age_s`` keeps its
value and is flagged (``gas_stale``/``wind_stale`` = 1, with ``gas_age_s``/``wind_age_s``), and
the log says so once per stale spell; before the first frame the values are NaN.

The maths is the simulated models' (:mod:`.frames`): MQ-3 counts → concentration above the
baseline (the baseline from the calibration file of ``hardware calibrate-mq3``), and the
WindSonic's direction turned from its frame into the arena's with the robot's heading and the
mounting offset, with the robot's own motion added back (``remove_robot_motion``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from oslkit.errors import ConfigError
from oslkit.extras import require
from oslkit.interfaces import Sensor
from oslkit.types import RobotState

from .calibration import read_calibration
from .frames import VelocityEstimator, counts_to_concentration, true_wind, world_wind_from_sensor
from .protocols import MQ3Parser, WindSonicParser
from .serial_link import SerialLink

__all__ = ["MQ3SerialConfig", "MQ3SerialSensor", "WindSonicSerialConfig",
           "WindSonicSerialSensor"]

log = logging.getLogger(__name__)


def _check_port(port: str, field: str) -> None:
    if not port:
        raise ValueError(f"{field} must name a serial port (/dev/oslkit-mq3, /dev/ttyUSB0, or a "
                         f"pyserial URL such as loop://)")


def _check_ages(config: Any) -> None:
    if not config.max_age_s > 0:
        raise ValueError(f"max_age_s must be > 0 s; got {config.max_age_s}")
    if config.first_frame_timeout_s < 0:
        raise ValueError(f"first_frame_timeout_s must be ≥ 0 s (0: do not wait); got "
                         f"{config.first_frame_timeout_s}")
    if config.baudrate <= 0:
        raise ValueError(f"baudrate must be > 0; got {config.baudrate}")


@dataclass
class MQ3SerialConfig:
    """The MQ-3 reader sketch (hardware/arduino/mq3_reader) on a serial port."""

    #: the port: the udev name (hardware/udev), /dev/ttyUSB0, COM3, or a pyserial URL
    port: str = "/dev/oslkit-mq3"
    baudrate: int = 115200
    #: the calibration file of `python -m oslkit hardware calibrate-mq3`; null: baseline_counts
    calibration: Optional[str] = None
    #: the clean-air reading (counts) when no calibration file is given
    baseline_counts: float = 100.0
    #: concentration_norm = concentration / this (the simulated mq3's span)
    full_scale_counts: float = 600.0
    #: a reading older than this (s) is flagged in gas_stale (the sketch sends 10 per second)
    max_age_s: float = 0.5
    #: wait this long for the first valid frame when the first batch starts; 0: do not wait
    first_frame_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        _check_port(self.port, "port")
        _check_ages(self)
        if self.baseline_counts < 0:
            raise ValueError(f"baseline_counts must be ≥ 0; got {self.baseline_counts}")
        if not self.full_scale_counts > 0:
            raise ValueError(f"full_scale_counts must be > 0; got {self.full_scale_counts}")


@dataclass
class WindSonicSerialConfig:
    """A Gill WindSonic (Gill polar continuous format, its default) on a serial port."""

    port: str = "/dev/oslkit-windsonic"
    #: the WindSonic's default is 9600 baud 8N1
    baudrate: int = 9600
    #: the angle from the robot's forward axis to the WindSonic's North mark, clockwise seen
    #: from above (0: the mark points forward; hardware/README.md)
    mount_offset_deg: float = 0.0
    #: add the robot's own velocity back to the measured (apparent) wind, so that wind_u,
    #: wind_v are the air's velocity over the ground; off for a sensor that sits still on a
    #: bench while a simulated robot moves
    remove_robot_motion: bool = True
    #: a reading older than this (s) is flagged in wind_stale; the default output is 1 Hz
    #: (configure 4 Hz for a tighter age)
    max_age_s: float = 1.5
    first_frame_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        _check_port(self.port, "port")
        _check_ages(self)
        if not math.isfinite(self.mount_offset_deg):
            raise ValueError(f"mount_offset_deg must be a finite angle; got {self.mount_offset_deg}")


class _SerialSensor(Sensor):
    """What both serial sensors share: the link, the clock, the age and the stale flag."""

    device = ""
    #: the registered name, for messages (``sensor@sensors.chemical=mq3_serial``)
    option = ""
    parser_class: Any = None
    age_channel = ""

    def __init__(self, config: Any, context) -> None:
        super().__init__(config, context)
        self.by = f"sensor@{context.slot}={self.option}"
        require("serial", by=self.by, extra="hardware", package="pyserial")
        port = config.port
        if "://" not in port and port.startswith("/dev/") and not Path(port).exists():
            raise ConfigError(f"{context.slot}.port: the {self.device}'s serial port {port} does "
                              f"not exist; plug it in, or name the port it has (ls /dev/ttyUSB* "
                              f"/dev/ttyACM*; udev names: hardware/README.md)")
        # the run's clock: a robot platform's now_s() (its ROS clock), else the wall clock
        try:
            platform = context.platform
        except LookupError:  # built on its own (unit tests)
            platform = None
        self.clock = platform.now_s if platform is not None else time.monotonic
        self.link = SerialLink(self.device, port, config.baudrate, self.parser_class(),
                               by=self.by, clock=self.clock)
        self._stale = False

    @classmethod
    def contract_example(cls, workdir: Path) -> dict:
        # pyserial's loopback port: opens anywhere, sends nothing (the readings are NaN)
        return {"port": "loop://", "first_frame_timeout_s": 0.0}

    def _open(self) -> None:
        if not self.link.is_open:
            self.link.open()
            self.link.wait_first_frame(self.config.first_frame_timeout_s)

    def reset(self, batch_size: int) -> None:
        self._open()

    def _latest(self) -> tuple[Any, float]:
        """The latest frame and its age (s; inf before the first), with the stale flag logged."""
        self._open()
        frame, stamp = self.link.latest()
        age = math.inf if stamp is None else max(self.clock() - stamp, 0.0)
        stale = age > self.config.max_age_s
        if stale and not self._stale:
            log.warning("%s on %s: the latest reading is %.2f s old (max_age_s %g); flagged in "
                        "%s", self.device, self.config.port, age, self.config.max_age_s,
                        self.age_channel.replace("_age_s", "_stale"))
        self._stale = stale
        return frame, age

    def close(self) -> None:
        self.link.close()


class MQ3SerialSensor(_SerialSensor):
    """The MQ-3 reader on a serial port: counts → concentration through the calibration.

    Channels: ``gas_adc_counts`` (the latest raw reading), ``concentration`` (counts above the
    baseline, ≥ 0, as the simulated ``mq3``), ``concentration_norm``, ``concentration_ppm``
    (NaN without a calibrated gain), ``gas_age_s`` and ``gas_stale`` (1.0 when older than
    ``max_age_s``).
    """

    Config = MQ3SerialConfig
    channels = ("concentration", "concentration_norm", "gas_adc_counts", "concentration_ppm",
                "gas_age_s", "gas_stale")
    device = "MQ-3"
    option = "mq3_serial"
    parser_class = MQ3Parser
    age_channel = "gas_age_s"

    def __init__(self, config: MQ3SerialConfig, context) -> None:
        super().__init__(config, context)
        self.baseline_counts = config.baseline_counts
        self.gain_counts_per_ppm: Optional[float] = None
        if config.calibration:
            cal = read_calibration(config.calibration)
            self.baseline_counts = float(cal.baseline_counts)
            self.gain_counts_per_ppm = cal.gain_counts_per_ppm
            log.info("MQ-3 calibration %s: baseline %.1f counts, gain %s counts/ppm",
                     config.calibration, self.baseline_counts, self.gain_counts_per_ppm)

    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        frame, age = self._latest()
        n = len(agent_ids)
        counts = np.full(n, np.nan if frame is None else float(frame.adc_counts))
        above, norm = counts_to_concentration(counts, self.baseline_counts,
                                              self.config.full_scale_counts)
        gain = self.gain_counts_per_ppm
        ppm = above / gain if gain else np.full(n, np.nan)
        return {"gas_adc_counts": counts, "concentration": above, "concentration_norm": norm,
                "concentration_ppm": ppm, "gas_age_s": np.full(n, age),
                "gas_stale": np.full(n, float(age > self.config.max_age_s))}


class WindSonicSerialSensor(_SerialSensor):
    """The WindSonic on a serial port, turned into the arena's frame.

    Channels: ``wind_u``, ``wind_v`` (world frame, m/s; NaN below the instrument's direction
    threshold or before the first frame), ``wind_speed_mps`` (of wind_u, wind_v; the measured
    speed when calm), ``wind_direction_sensor_deg`` (as the instrument sent it: from, clockwise
    from its North mark; NaN when blank), ``wind_speed_sensor_mps``, ``wind_age_s``,
    ``wind_stale``.
    """

    Config = WindSonicSerialConfig
    channels = ("wind_u", "wind_v", "wind_speed_mps", "wind_direction_sensor_deg",
                "wind_speed_sensor_mps", "wind_age_s", "wind_stale")
    device = "WindSonic"
    option = "windsonic_serial"
    parser_class = WindSonicParser
    age_channel = "wind_age_s"

    def __init__(self, config: WindSonicSerialConfig, context) -> None:
        super().__init__(config, context)
        self._velocity = VelocityEstimator(context.dt_s, context.world.area.unit_m)

    def reset(self, batch_size: int) -> None:
        super().reset(batch_size)
        self._velocity.reset(batch_size)

    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        frame, age = self._latest()
        n = len(agent_ids)
        speed = np.full(n, np.nan if frame is None else frame.speed_mps)
        known = frame is not None and frame.direction_deg is not None
        from_deg = np.full(n, float(frame.direction_deg) if known else np.nan)
        heading = np.broadcast_to(np.asarray(state.heading_rad, dtype=float), (n,))
        u, v = world_wind_from_sensor(speed, from_deg, heading, self.config.mount_offset_deg)
        velocity = self._velocity(np.asarray(state.position, dtype=float), agent_ids)
        if self.config.remove_robot_motion and known:
            uv = true_wind(np.stack([u, v], axis=1), velocity)
            u, v = uv[:, 0], uv[:, 1]
        world_speed = np.hypot(u, v) if known else speed
        return {"wind_u": u, "wind_v": v, "wind_speed_mps": world_speed,
                "wind_direction_sensor_deg": from_deg, "wind_speed_sensor_mps": speed,
                "wind_age_s": np.full(n, age),
                "wind_stale": np.full(n, float(age > self.config.max_age_s))}
