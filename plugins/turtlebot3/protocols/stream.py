"""What the device parsers share: the XOR checksum and the per-reason drop counters.

Standard library only, Python ≥ 3.8 (the robot's Python; see the package docstring).
"""

from __future__ import annotations

from typing import Dict

__all__ = ["DropReason", "ParserStats", "xor_checksum"]


class DropReason:
    """Why a frame was dropped (the keys of :attr:`ParserStats.dropped`)."""

    #: the frame's checksum does not match its bytes
    CHECKSUM = "checksum"
    #: the frame was cut short: a new frame started, or the stream ended, before it was complete
    TRUNCATED = "truncated"
    #: bytes outside any frame (line noise, a wrong baud rate, another device's output); one
    #: count per run of such bytes
    GARBAGE = "garbage"
    #: the checksum matches but a field is missing or out of range (a firmware or format mismatch)
    MALFORMED = "malformed"
    #: the device says this measurement is invalid (WindSonic: an axis failed; MQ-3: warming up)
    STATUS = "status"
    #: the device reports a fault of its own (WindSonic: NVM/ROM checksum; MQ-3: ADC at a rail)
    DEVICE_ERROR = "device_error"

    ALL = (CHECKSUM, TRUNCATED, GARBAGE, MALFORMED, STATUS, DEVICE_ERROR)


class ParserStats:
    """Counters of one parser: valid frames, drops by reason, and sequence gaps.

    Attributes:
        frames: valid frames returned.
        dropped: reason (:class:`DropReason`) → frames (or garbage runs) dropped.
        gap_frames: frames missing between consecutive sequence numbers (lost on the wire or
            dropped here); protocols without a sequence number leave it at 0.
        gaps: how many times the sequence jumped.
        restarts: how many times the sequence started again (the device was reset).
        last_status: the status code of the last frame dropped for its status, or None.
    """

    def __init__(self) -> None:
        self.frames = 0
        self.dropped = {reason: 0 for reason in DropReason.ALL}  # type: Dict[str, int]
        self.gap_frames = 0
        self.gaps = 0
        self.restarts = 0
        self.last_status = None  # type: object

    def drop(self, reason: str) -> None:
        self.dropped[reason] += 1

    @property
    def total_dropped(self) -> int:
        return sum(self.dropped.values())

    def as_dict(self) -> Dict[str, int]:
        """Flat counters, for logs and records: ``frames``, ``dropped_<reason>``, ``gap_frames``…"""
        out = {"frames": self.frames}
        out.update({"dropped_" + k: v for k, v in self.dropped.items()})
        out.update(gap_frames=self.gap_frames, gaps=self.gaps, restarts=self.restarts)
        return out

    def __repr__(self) -> str:
        return "ParserStats(%s)" % ", ".join("%s=%d" % kv for kv in self.as_dict().items())


def xor_checksum(data: bytes) -> int:
    """The XOR of every byte of ``data`` (0 for none): both devices' 8-bit checksum."""
    value = 0
    for byte in bytearray(data):
        value ^= byte
    return value
