"""Reading a serial port in the calling thread for a while (the ``hardware`` commands)."""

from __future__ import annotations

import time
from typing import Any, Callable, Optional

from .serial_link import DeviceError

__all__ = ["collect"]


def collect(ser: Any, parser: Any, seconds: float, device: str, port: str,
            on_frame: Optional[Callable[[Any], None]] = None) -> list:
    """The valid frames ``parser`` finds in what ``ser`` sends during ``seconds``; a port that
    fails is a :class:`DeviceError` naming the device."""
    frames: list = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            data = ser.read(max(1, ser.in_waiting))
        except Exception as exc:  # pyserial raises SerialException, OSError, TypeError…
            raise DeviceError(f"the {device} on serial port {port} stopped: the port "
                              f"disappeared or failed ({exc})") from None
        for frame in parser.feed(data) if data else ():
            frames.append(frame)
            if on_frame is not None:
                on_frame(frame)
    return frames
