"""What the real MQ-3 and WindSonic sensors share, whatever brings their readings in.

``mq3_serial``/``windsonic_serial`` (:mod:`.serial_sensors`, a serial port read here) and
``mq3_ros``/``windsonic_ros`` (:mod:`.ros_sensors`, topics from the robot-side node) differ only
in where the latest reading comes from. Everything else is here, once:

* :class:`LatestReadingSensor`: the run's clock (the platform's ``now_s()``, else the monotonic
  wall clock), the age of the latest reading and its stale flag (logged once per stale spell);
* :class:`MQ3Reading`: counts → ``concentration`` through the calibration file, and the gas
  channels;
* :class:`WindSonicReading`: the instrument's frame → the arena's, with the robot's heading, the
  mounting offset and its own motion removed (:mod:`.frames`), and the wind channels;
* the config fields both sources of a device share (:class:`MQ3ReadingConfig`,
  :class:`WindSonicReadingConfig`);
* the raw frames on disk (``run_dir/frames/<device>.csv``, :mod:`.frame_log`): a source calls
  :meth:`LatestReadingSensor._open_frames` when it opens its device and
  :meth:`LatestReadingSensor._record_frame` for every frame it receives.

A subclass provides :meth:`LatestReadingSensor._fetch` (the latest reading and the clock time
it was taken, or ``(None, None)``) and :attr:`LatestReadingSensor.where` (for messages).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from enum import Enum
from typing import Any, Optional

import numpy as np

from oslkit.errors import ServiceError, TrialAborted
from oslkit.interfaces import Sensor
from oslkit.types import RobotState

from .calibration import read_calibration
from .frame_log import MQ3_COLUMNS, WINDSONIC_COLUMNS, FrameLog, escape_raw, frame_columns
from .frames import VelocityEstimator, counts_to_concentration, true_wind, world_wind_from_sensor

__all__ = ["LatestReadingSensor", "MQ3Reading", "MQ3ReadingConfig", "WindSonicReading",
           "WindSonicReadingConfig"]

log = logging.getLogger(__name__)


def check_ages(config: Any) -> None:
    """The age settings every real sensor has: ``max_age_s`` > 0, ``first_frame_timeout_s`` ≥ 0."""
    if not config.max_age_s > 0:
        raise ValueError(f"max_age_s must be > 0 s; got {config.max_age_s}")
    if config.first_frame_timeout_s < 0:
        raise ValueError(f"first_frame_timeout_s must be ≥ 0 s (0: do not wait); got "
                         f"{config.first_frame_timeout_s}")


class OnStale(str, Enum):
    """What a reading older than ``max_age_s`` does."""

    #: the trial ends ``aborted`` with the reason (:class:`oslkit.errors.TrialAborted`)
    abort = "abort"
    #: the value is kept and flagged in the ``*_stale`` channel
    flag = "flag"


@dataclass
class MQ3ReadingConfig:
    """How MQ-3 counts become a concentration, and how old a reading may be."""

    #: the calibration file of `python -m oslkit hardware calibrate-mq3`; null: baseline_counts
    calibration: Optional[str] = None
    #: the clean-air reading (counts) when no calibration file is given
    baseline_counts: float = 100.0
    #: concentration_norm = concentration / this (the simulated mq3's span)
    full_scale_counts: float = 600.0
    #: a reading older than this (s) is stale (the sketch sends 10 per second)
    max_age_s: float = 0.5
    #: a stale reading ends the trial as aborted ("abort"; the turtlebot3 actuator's watchdog
    #: stops the robot at once), or is only flagged in gas_stale ("flag")
    on_stale: OnStale = OnStale.abort
    #: wait this long for the first valid reading when the first batch starts; 0: do not wait
    first_frame_timeout_s: float = 5.0
    #: append every frame received to run_dir/frames/mq3.csv (docs/hardware.md, "Raw frames")
    record_frames: bool = True

    def __post_init__(self) -> None:
        check_ages(self)
        if self.baseline_counts < 0:
            raise ValueError(f"baseline_counts must be ≥ 0; got {self.baseline_counts}")
        if not self.full_scale_counts > 0:
            raise ValueError(f"full_scale_counts must be > 0; got {self.full_scale_counts}")


@dataclass
class WindSonicReadingConfig:
    """How the WindSonic's reading is turned into the arena's frame, and how old it may be."""

    #: the angle from the robot's forward axis to the WindSonic's North mark, clockwise seen
    #: from above (0: the mark points forward; hardware/README.md)
    mount_offset_deg: float = 0.0
    #: add the robot's own velocity back to the measured (apparent) wind, so that wind_u,
    #: wind_v are the air's velocity over the ground; off for a sensor that sits still on a
    #: bench while a simulated robot moves
    remove_robot_motion: bool = True
    #: a reading older than this (s) is stale; the default output is 1 Hz (configure 4 Hz for
    #: a tighter age)
    max_age_s: float = 1.5
    #: as the MQ-3's: "abort" the trial, or "flag" the reading in wind_stale
    on_stale: OnStale = OnStale.abort
    first_frame_timeout_s: float = 5.0
    #: append every frame received to run_dir/frames/windsonic.csv (docs/hardware.md)
    record_frames: bool = True

    def __post_init__(self) -> None:
        check_ages(self)
        if not math.isfinite(self.mount_offset_deg):
            raise ValueError(f"mount_offset_deg must be a finite angle; got {self.mount_offset_deg}")


class LatestReadingSensor(Sensor):
    """A real sensor that reports its device's latest reading with its age on the run's clock."""

    #: the device in words, for messages ("MQ-3", "WindSonic")
    device = ""
    #: the registered name, for messages (``sensor@sensors.chemical=mq3_serial``)
    option = ""
    age_channel = ""
    #: the frame file's name (``frames/<frame_stem>.csv``) and the device's columns in it
    frame_stem = ""
    frame_fields: tuple[str, ...] = ()

    def __init__(self, config: Any, context) -> None:
        super().__init__(config, context)
        self.by = f"sensor@{context.slot}={self.option}"
        self._run_dir = context.run_dir
        #: the raw frames' file, once the device is open (None: not recorded)
        self.frames: Optional[FrameLog] = None
        self._frames_opened = False
        #: batches started (reset) so far − 1, and (batch, step) of the last read: the frame
        #: rows' join key to steps.csv (one tuple: the reader thread reads it whole)
        self.batch = -1
        self._served = (-1, -1)
        # the run's clock: a robot platform's now_s() (its ROS clock), else the wall clock
        try:
            platform = context.platform
        except LookupError:  # built on its own (unit tests)
            platform = None
        self.platform = platform
        self.clock = platform.now_s if platform is not None else time.monotonic
        self._stale = False

    @property
    def where(self) -> str:
        """Where the readings come from, for messages (a port, a topic)."""
        return ""

    def _fetch(self) -> tuple[Any, Optional[float]]:
        """The latest reading and the clock time it was taken; ``(None, None)`` before one."""
        raise NotImplementedError

    def reset(self, batch_size: int) -> None:
        super().reset(batch_size)
        self.batch += 1
        self._served = (self.batch, -1)

    def reading_age_s(self) -> float:
        """The latest reading's age on the run's clock (inf before the first); cheap, for
        watchdogs in other threads."""
        _, stamp = self._fetch()
        return math.inf if stamp is None else max(self.clock() - stamp, 0.0)

    def stale_reason(self) -> Optional[str]:
        """Why the reading is too old to go on with (``on_stale=abort``), or None."""
        if self.config.on_stale != OnStale.abort or self.batch < 0:
            return None
        age = self.reading_age_s()
        if age <= self.config.max_age_s or math.isinf(age):  # none yet: not "went quiet"
            return None
        return (f"the {self.device} on {self.where} went quiet: its latest reading is "
                f"{age:.2f} s old (max_age_s {self.config.max_age_s:g})")

    def wait_for_fresh(self) -> None:
        """Wait (up to ``first_frame_timeout_s``) for a reading younger than ``max_age_s``: a
        batch after an aborted one starts only with a working sensor; a ServiceError (the run
        stops) if none comes."""
        timeout_s = self.config.first_frame_timeout_s
        if self.config.on_stale != OnStale.abort or timeout_s <= 0:
            return
        deadline = time.monotonic() + timeout_s
        while self.reading_age_s() > self.config.max_age_s:
            if time.monotonic() > deadline:
                raise ServiceError(f"{self.by}: no fresh reading from the {self.device} on "
                                   f"{self.where} within {timeout_s:g} s (first_frame_timeout_s)"
                                   f"; the last is {self.reading_age_s():.2f} s old: check the "
                                   f"device and the robot-side node (hardware/README.md)")
            time.sleep(0.02)

    def _open_frames(self) -> None:
        """Open the frame file (once) when the run has a folder and ``record_frames`` is on."""
        if self._frames_opened:
            return
        self._frames_opened = True
        if self._run_dir is not None and getattr(self.config, "record_frames", False):
            self.frames = FrameLog.for_sensor(self._run_dir, self.frame_stem, self.context.slot,
                                              frame_columns(self.frame_fields))
            log.info("%s on %s: recording its frames in %s", self.device, self.where,
                     self.frames.path)

    def _record_frame(self, recv_time_s: float, stamp_s: Optional[float], fields: tuple,
                      raw: Optional[bytes] = None, reason: Optional[str] = None) -> None:
        """Queue one frame's row (``reason``: why it was dropped; None: a valid frame)."""
        frames = self.frames
        if frames is not None:
            batch, step = self._served
            frames.write((recv_time_s, stamp_s, batch, step, int(reason is None), reason,
                          *fields, None if raw is None else escape_raw(raw)))

    def close(self) -> None:
        frames, self.frames = self.frames, None
        if frames is not None:
            frames.close()
            # none recorded: a run that failed before its first frame (no sensor node) ends
            # with its error line, not with this one after it
            log.log(logging.INFO if frames.rows_written else logging.DEBUG,
                    "%s on %s: %d frames recorded in %s", self.device, self.where,
                    frames.rows_written, frames.path)
        super().close()

    def _latest(self, step: Optional[int] = None) -> tuple[Any, float]:
        """The latest reading and its age (s; inf before the first), with the stale flag logged;
        ``step``: the loop step it is read for (the frame rows' ``step``)."""
        frame, stamp = self._fetch()
        if step is not None:
            self._served = (self.batch, int(step))
        age = math.inf if stamp is None else max(self.clock() - stamp, 0.0)
        stale = age > self.config.max_age_s
        if stale and math.isfinite(age) and self.config.on_stale == OnStale.abort:
            self._stale = True
            raise TrialAborted(f"the {self.device} on {self.where} went quiet: its latest "
                               f"reading is {age:.2f} s old (max_age_s {self.config.max_age_s:g})")
        if stale and not self._stale:
            log.warning("%s on %s: the latest reading is %.2f s old (max_age_s %g); flagged in "
                        "%s", self.device, self.where, age, self.config.max_age_s,
                        self.age_channel.replace("_age_s", "_stale"))
        self._stale = stale
        return frame, age


class MQ3Reading(LatestReadingSensor):
    """MQ-3 counts → concentration through the calibration; the reading has ``adc_counts``.

    Channels: ``gas_adc_counts`` (the latest raw reading), ``concentration`` (counts above the
    baseline, ≥ 0, as the simulated ``mq3``), ``concentration_norm``, ``concentration_ppm``
    (NaN without a calibrated gain), ``gas_age_s`` and ``gas_stale`` (1.0 when older than
    ``max_age_s``).
    """

    channels = ("concentration", "concentration_norm", "gas_adc_counts", "concentration_ppm",
                "gas_age_s", "gas_stale")
    device = "MQ-3"
    age_channel = "gas_age_s"
    frame_stem = "mq3"
    frame_fields = MQ3_COLUMNS

    def __init__(self, config: Any, context) -> None:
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
        frame, age = self._latest(step)
        n = len(agent_ids)
        counts = np.full(n, np.nan if frame is None else float(frame.adc_counts))
        above, norm = counts_to_concentration(counts, self.baseline_counts,
                                              self.config.full_scale_counts)
        gain = self.gain_counts_per_ppm
        ppm = above / gain if gain else np.full(n, np.nan)
        return {"gas_adc_counts": counts, "concentration": above, "concentration_norm": norm,
                "concentration_ppm": ppm, "gas_age_s": np.full(n, age),
                "gas_stale": np.full(n, float(age > self.config.max_age_s))}


class WindSonicReading(LatestReadingSensor):
    """The WindSonic's reading (``speed_mps``, ``direction_deg`` or None) in the arena's frame.

    Channels: ``wind_u``, ``wind_v`` (world frame, m/s; NaN below the instrument's direction
    threshold or before the first reading), ``wind_speed_mps`` (of wind_u, wind_v; the measured
    speed when calm), ``wind_direction_sensor_deg`` (as the instrument sent it: from, clockwise
    from its North mark; NaN when blank), ``wind_speed_sensor_mps``, ``wind_age_s``,
    ``wind_stale``.
    """

    channels = ("wind_u", "wind_v", "wind_speed_mps", "wind_direction_sensor_deg",
                "wind_speed_sensor_mps", "wind_age_s", "wind_stale")
    device = "WindSonic"
    age_channel = "wind_age_s"
    frame_stem = "windsonic"
    frame_fields = WINDSONIC_COLUMNS

    def __init__(self, config: Any, context) -> None:
        super().__init__(config, context)
        self._velocity = VelocityEstimator(context.dt_s, context.world.area.unit_m)

    def reset(self, batch_size: int) -> None:
        super().reset(batch_size)
        self._velocity.reset(batch_size)

    def read(self, state: RobotState, step: int, agent_ids: np.ndarray) -> dict[str, np.ndarray]:
        frame, age = self._latest(step)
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
