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

The maths is the simulated models' (:mod:`.frames`), shared with ``mq3_ros``/``windsonic_ros``
through :mod:`.readings`: MQ-3 counts → concentration above the
baseline (the baseline from the calibration file of ``hardware calibrate-mq3``), and the
WindSonic's direction turned from its frame into the arena's with the robot's heading and the
mounting offset, with the robot's own motion added back (``remove_robot_motion``).

With a run folder and ``record_frames`` on, every frame the port delivers, valid or dropped
(with the reason and its raw bytes), is appended to ``run_dir/frames/mq3.csv`` /
``windsonic.csv`` (:mod:`.frame_log`; docs/hardware.md, "Raw frames").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from oslkit.errors import ConfigError
from oslkit.extras import require

from .frame_log import RecordingParser
from .protocols import MQ3Parser, WindSonicParser
from .protocols.wind_vector import vector_from_reading
from .readings import MQ3Reading, MQ3ReadingConfig, WindSonicReading, WindSonicReadingConfig
from .serial_link import SerialLink

__all__ = ["MQ3SerialConfig", "MQ3SerialSensor", "WindSonicSerialConfig",
           "WindSonicSerialSensor"]


def _check_port(config: Any) -> None:
    if not config.port:
        raise ValueError("port must name a serial port (/dev/oslkit-mq3, /dev/ttyUSB0, or a "
                         "pyserial URL such as loop://)")
    if config.baudrate <= 0:
        raise ValueError(f"baudrate must be > 0; got {config.baudrate}")


@dataclass
class MQ3SerialConfig(MQ3ReadingConfig):
    """The MQ-3 reader sketch (hardware/arduino/mq3_reader) on a serial port."""

    #: the port: the udev name (hardware/udev), /dev/ttyUSB0, COM3, or a pyserial URL
    port: str = "/dev/oslkit-mq3"
    baudrate: int = 115200

    def __post_init__(self) -> None:
        _check_port(self)
        super().__post_init__()


@dataclass
class WindSonicSerialConfig(WindSonicReadingConfig):
    """A Gill WindSonic (Gill polar continuous format, its default) on a serial port."""

    port: str = "/dev/oslkit-windsonic"
    #: the WindSonic's default is 9600 baud 8N1
    baudrate: int = 9600

    def __post_init__(self) -> None:
        _check_port(self)
        super().__post_init__()


class _SerialSource:
    """The serial half of a serial sensor (a mixin before :class:`~.readings.MQ3Reading` or
    :class:`~.readings.WindSonicReading`): the link, opened when the first batch starts."""

    parser_class: Any = None
    #: the byte a frame starts with (for the raw bytes of each frame in the frame file)
    frame_start = b"$"
    config: Any
    device: str

    def __init__(self, config: Any, context) -> None:
        super().__init__(config, context)  # type: ignore[call-arg]
        require("serial", by=self.by, extra="hardware", package="pyserial")
        port = config.port
        if "://" not in port and port.startswith("/dev/") and not Path(port).exists():
            raise ConfigError(f"{context.slot}.port: the {self.device}'s serial port {port} does "
                              f"not exist; plug it in, or name the port it has (ls /dev/ttyUSB* "
                              f"/dev/ttyACM*; udev names: hardware/README.md)")
        self.link = SerialLink(self.device, port, config.baudrate, self.parser_class(),
                               by=self.by, clock=self.clock)

    @classmethod
    def contract_example(cls, workdir: Path) -> dict:
        # pyserial's loopback port: opens anywhere, sends nothing (the readings are NaN)
        return {"port": "loop://", "first_frame_timeout_s": 0.0}

    @property
    def where(self) -> str:
        return self.config.port

    def _open(self) -> None:
        if not self.link.is_open:
            self._open_frames()  # type: ignore[attr-defined]
            if self.frames is not None:  # type: ignore[attr-defined]
                self.link.parser = RecordingParser(self.link.parser, self.frame_start,
                                                   self._on_frame, self._on_drop)
            self.link.open()
            self.link.wait_first_frame(self.config.first_frame_timeout_s)

    def reset(self, batch_size: int) -> None:
        super().reset(batch_size)  # type: ignore[misc]
        self._open()  # after: frames of the first-frame wait belong to this batch
        self.wait_for_fresh()  # a trial starts only with a working sensor

    def _frame_fields(self, frame: Any) -> tuple:
        """A valid frame's device columns (:mod:`.frame_log`)."""
        raise NotImplementedError

    def _on_frame(self, frame: Any, raw: bytes) -> None:  # the reader thread
        self._record_frame(self.clock(), None, self._frame_fields(frame), raw)  # type: ignore

    def _on_drop(self, reason: str, raw: bytes, status: Any) -> None:  # the reader thread
        fields = tuple(status if name == "status" else None
                       for name in self.frame_fields)  # type: ignore[attr-defined]
        self._record_frame(self.clock(), None, fields, raw, reason)  # type: ignore

    def _fetch(self) -> tuple[Any, Optional[float]]:
        self._open()
        return self.link.latest()

    def close(self) -> None:
        self.link.close()
        if isinstance(self.link.parser, RecordingParser):
            self.link.parser.finish()  # a drop still waiting for its line to end
        super().close()  # type: ignore[misc]


class MQ3SerialSensor(_SerialSource, MQ3Reading):
    """The MQ-3 reader on a serial port: counts → concentration through the calibration
    (channels: :class:`~.readings.MQ3Reading`)."""

    Config = MQ3SerialConfig
    option = "mq3_serial"
    parser_class = MQ3Parser

    def _frame_fields(self, frame: Any) -> tuple:
        return frame.seq, frame.adc_counts, frame.status


class WindSonicSerialSensor(_SerialSource, WindSonicReading):
    """The WindSonic on a serial port, turned into the arena's frame (channels:
    :class:`~.readings.WindSonicReading`)."""

    Config = WindSonicSerialConfig
    option = "windsonic_serial"
    parser_class = WindSonicParser
    frame_start = b"\x02"  # STX

    def _frame_fields(self, frame: Any) -> tuple:
        x, y = vector_from_reading(frame.speed_mps, frame.direction_deg)
        return (frame.direction_deg, frame.speed_mps, x, y, frame.speed, frame.units,
                frame.status)
