"""A serial device read in a background thread: the latest valid frame, its time, the counters.

:class:`SerialLink` opens a port with pyserial (imported on open, through
:func:`oslkit.extras.require`: the ``hardware`` extra), feeds every chunk it reads to one of
the device parsers (:mod:`.protocols`) and keeps the last valid frame with the time it arrived.
The loop's thread never waits for the device; a reader that stops (the port disappeared) is
reported on the next call as a :class:`DeviceError` naming the device and the port.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable, Optional

from oslkit.errors import ConfigError, ServiceError
from oslkit.extras import require

__all__ = ["DeviceError", "DeviceOpenError", "SerialLink", "open_serial"]

log = logging.getLogger(__name__)


class DeviceOpenError(ConfigError):
    """A serial port cannot be opened (wrong name, no permission, unplugged): a setup mistake."""


class DeviceError(ServiceError):
    """A serial device stopped during a run (the port disappeared) or never sent a valid frame."""


def open_serial(port: str, baudrate: int, *, device: str, by: str, timeout_s: float = 0.2) -> Any:
    """An open pyserial port (``port`` may also be a pyserial URL such as ``loop://``)."""
    serial = require("serial", by=by, extra="hardware", package="pyserial")
    try:
        return serial.serial_for_url(port, baudrate=baudrate, timeout=timeout_s)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise DeviceOpenError(f"cannot open the {device}'s serial port {port!r} ({exc}); check "
                              f"the cable, the port name (see hardware/README.md for the udev "
                              f"names) and that you are in the dialout group") from None


class SerialLink:
    """Reads ``port`` in a daemon thread and parses it with ``parser`` (``feed(bytes)`` → frames,
    ``stats``).

    Args:
        device: the device in words, for messages ("MQ-3", "WindSonic").
        port, baudrate: where and how fast.
        parser: a :mod:`.protocols` parser.
        by: what opened it, as the user chose it (``sensor@sensors.chemical=mq3_serial``).
        clock: the time source stamping each frame (seconds); the run's clock.
    """

    def __init__(self, device: str, port: str, baudrate: int, parser: Any, *, by: str,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.device, self.port, self.baudrate, self.by = device, port, baudrate, by
        self.parser = parser
        self.clock = clock
        self._cond = threading.Condition()
        self._latest: Any = None
        self._stamp: Optional[float] = None
        self._error: Optional[BaseException] = None
        self._stop = threading.Event()
        self._serial: Any = None
        self._thread: Optional[threading.Thread] = None

    @property
    def stats(self) -> Any:
        return self.parser.stats

    @property
    def is_open(self) -> bool:
        return self._thread is not None

    def open(self) -> None:
        """Open the port and start reading (once; later calls do nothing)."""
        if self._thread is not None:
            return
        self._serial = open_serial(self.port, self.baudrate, device=self.device, by=self.by)
        self._thread = threading.Thread(target=self._run, name=f"oslkit-{self.device}-reader",
                                        daemon=True)
        self._thread.start()
        log.info("%s: reading %s at %d baud", self.device, self.port, self.baudrate)

    def _run(self) -> None:
        ser = self._serial
        while not self._stop.is_set():
            try:
                data = ser.read(max(1, ser.in_waiting))
            except Exception as exc:  # pyserial raises SerialException, OSError, TypeError…
                if not self._stop.is_set():
                    with self._cond:
                        self._error = exc
                        self._cond.notify_all()
                return
            if not data:
                continue
            with self._cond:
                frames = self.parser.feed(data)
                if frames:
                    self._latest, self._stamp = frames[-1], self.clock()
                self._cond.notify_all()

    def latest(self) -> tuple[Any, Optional[float]]:
        """(the last valid frame, the clock time it arrived), or (None, None) before the first.
        Raises :class:`DeviceError` once the reader has stopped on an error."""
        with self._cond:
            self.check()
            return self._latest, self._stamp

    def check(self) -> None:
        """Raise :class:`DeviceError` if the port failed."""
        if self._error is not None:
            raise DeviceError(f"the {self.device} on serial port {self.port} stopped: the port "
                              f"disappeared or failed ({self._error}); check its cable and "
                              f"power ({self._summary()})")

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) until ``predicate()`` holds; it is evaluated after every
        chunk read. Returns whether it held; raises :class:`DeviceError` if the port failed."""
        with self._cond:
            ok = self._cond.wait_for(lambda: self._error is not None or predicate(), timeout_s)
            self.check()
            return bool(ok)

    def wait_first_frame(self, timeout_s: float) -> None:
        """Wait for the first valid frame; none within ``timeout_s`` is a :class:`DeviceError`."""
        if timeout_s <= 0 or self.wait_until(lambda: self._stamp is not None, timeout_s):
            return
        raise DeviceError(f"no valid frame from the {self.device} on serial port {self.port} "
                          f"within {timeout_s:g} s ({self._summary()}); check the baud rate "
                          f"({self.baudrate}) and the device's output format (hardware/README.md)")

    def _summary(self) -> str:
        s = self.parser.stats
        drops = ", ".join(f"{k} {v}" for k, v in s.dropped.items() if v) or "none"
        return f"{s.frames} valid frames, dropped: {drops}"

    def close(self) -> None:
        """Stop the reader and close the port (idempotent)."""
        self._stop.set()
        ser, self._serial = self._serial, None
        if ser is not None:
            try:
                ser.cancel_read()
            except Exception:  # not every port type can cancel a read; the timeout ends it
                pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if ser is not None:
            try:
                ser.close()
            except Exception:  # a port that vanished may fail to close; nothing is left to do
                pass
        if self._thread is not None:
            log.info("%s on %s: %s", self.device, self.port, self._summary())
            self._thread = None
