"""The MQ-3 reader's line protocol (``hardware/arduino/mq3_reader``), parsed from a byte stream.

An Arduino Nano/Uno samples the MQ-3 module's analog output and prints one line per sample,
NMEA-style, at 115200 baud 8N1::

    $MQ3,<seq>,<adc>,<status>*<cc><CR><LF>
    $MQ3,417,123,0*31

=============  ================================================================================
``$``          start of a frame
``MQ3``        the talker: this protocol, version 1
``<seq>``      sequence number, decimal 0…65535, +1 per sample, wrapping to 0; it starts at 0
               when the board resets. A jump forward is a gap (samples lost on the wire or
               dropped here, counted); a jump backward is a restart
``<adc>``      the ADC reading, decimal counts (0…1023 on a 10-bit Nano/Uno; the sketch may
               average several conversions, never beyond 65535)
``<status>``   decimal: ``0`` OK; ``1`` warming up (the heater's preheat time after power-on
               has not passed; the reading drifts); ``2`` ADC at a rail (0 or full scale: the
               module is unplugged, shorted or saturated). ``1`` (and any other unknown code)
               drops the frame as ``status``, ``2`` as ``device_error``
``*<cc>``      checksum: the XOR of the bytes between ``$`` and ``*``, two hex digits
``<CR><LF>``   end of the frame
=============  ================================================================================

Lines starting with ``#`` are comments (the sketch's banner after a reset, e.g.
``# oslkit mq3_reader v1 pin=A0 rate_hz=10 preheat_s=120``): not frames and not drops; the
last one is kept in :attr:`MQ3Parser.banner`.

Standard library only, Python ≥ 3.8 (shared with the robot-side node).
"""

from __future__ import annotations

import re
from typing import List, NamedTuple, Optional

from .stream import DropReason, ParserStats, xor_checksum

__all__ = ["MQ3Frame", "MQ3Parser", "STATUS_TEXT", "TALKER", "encode_mq3"]

TALKER = "MQ3"
SEQ_MODULO = 65536

#: status code → meaning
STATUS_TEXT = {0: "OK", 1: "warming up", 2: "ADC at a rail (module unplugged, shorted or saturated)"}
_DEVICE_ERRORS = (2,)

#: the longest line we wait for (a frame is ≤ 27 bytes); beyond it the bytes are garbage
MAX_LINE_BYTES = 48
MAX_BANNER_BYTES = 200

_INT = re.compile(r"^\d{1,5}$")
_HEX = "0123456789abcdefABCDEF"


class MQ3Frame(NamedTuple):
    """One valid sample."""

    #: the sketch's sequence number, 0…65535
    seq: int
    #: the ADC reading (counts)
    adc_counts: int
    #: the status code (0 for every valid frame)
    status: int


def encode_mq3(seq: int, adc_counts: int, status: int = 0) -> bytes:
    """The bytes the sketch prints for one sample (with CR LF): fixtures, rigs."""
    body = ("%s,%d,%d,%d" % (TALKER, seq % SEQ_MODULO, adc_counts, status)).encode("ascii")
    return b"$" + body + ("*%02X\r\n" % xor_checksum(body)).encode("ascii")


class MQ3Parser:
    """A streaming parser: ``feed(chunk)`` returns the valid frames the chunk completed.

    Frames may be split at any byte; the result and the counters do not depend on where.
    Bytes outside a frame other than CR/LF count as one ``garbage`` drop per run (a run ends at
    a line end or a ``$``); a frame interrupted by a new ``$`` or ended without its ``*cc`` is
    ``truncated``. Sequence gaps are counted over every frame that passed its checksum
    (including those dropped for their status, whose samples were not lost).
    """

    def __init__(self) -> None:
        self.stats = ParserStats()
        #: the last comment line the sketch printed (its banner), or None
        self.banner = None  # type: Optional[str]
        self._line = bytearray()
        self._state = 0  # 0: between frames, 1: in a frame, 2: in a comment
        self._junk = False
        self._last_seq = None  # type: Optional[int]

    def feed(self, data: bytes) -> List[MQ3Frame]:
        frames = []  # type: List[MQ3Frame]
        for byte in bytearray(data):
            self._byte(byte, frames)
        return frames

    def flush(self) -> None:
        """The stream ended: an unfinished frame is counted as truncated."""
        if self._state == 1:
            self.stats.drop(DropReason.TRUNCATED)
        self._state, self._junk = 0, False

    def _byte(self, byte: int, frames: List[MQ3Frame]) -> None:
        if byte == 0x24:  # "$": a frame starts, whatever came before
            if self._state == 1:
                self.stats.drop(DropReason.TRUNCATED)
            self._state, self._junk = 1, False
            del self._line[:]
        elif self._state == 1:
            if byte == 0x0A:
                self._state = 0
                frame = self._validate(bytes(self._line).rstrip(b"\r"))
                if frame is not None:
                    self.stats.frames += 1
                    frames.append(frame)
            elif len(self._line) >= MAX_LINE_BYTES:
                self.stats.drop(DropReason.GARBAGE)
                self._state, self._junk = 0, True
            else:
                self._line.append(byte)
        elif self._state == 2:
            if byte == 0x0A:
                self._state = 0
                self.banner = bytes(self._line).decode("ascii", "replace").strip() or None
            elif len(self._line) < MAX_BANNER_BYTES:
                self._line.append(byte)
        elif byte == 0x0A:
            self._junk = False
        elif byte == 0x23 and not self._junk:  # "#" at a line start: a comment
            self._state = 2
            del self._line[:]
        elif byte != 0x0D and not self._junk:
            self._junk = True
            self.stats.drop(DropReason.GARBAGE)

    def _validate(self, line: bytes) -> Optional[MQ3Frame]:
        body, star, check = line.rpartition(b"*")
        if not star:
            self.stats.drop(DropReason.TRUNCATED)
            return None
        text = check.decode("ascii", "replace")
        if len(text) < 2 and all(c in _HEX for c in text):
            self.stats.drop(DropReason.TRUNCATED)
            return None
        if len(text) != 2 or not all(c in _HEX for c in text):
            self.stats.drop(DropReason.MALFORMED)
            return None
        if int(text, 16) != xor_checksum(body):
            self.stats.drop(DropReason.CHECKSUM)
            return None
        fields = body.decode("ascii", "replace").split(",")
        if (len(fields) != 4 or fields[0] != TALKER
                or not all(_INT.match(f) for f in fields[1:])):
            self.stats.drop(DropReason.MALFORMED)
            return None
        seq, adc, status = (int(f) for f in fields[1:])
        if seq >= SEQ_MODULO or adc >= SEQ_MODULO or status > 255:
            self.stats.drop(DropReason.MALFORMED)
            return None
        self._sequence(seq)
        if status != 0:
            self.stats.last_status = status
            self.stats.drop(DropReason.DEVICE_ERROR if status in _DEVICE_ERRORS
                            else DropReason.STATUS)
            return None
        return MQ3Frame(seq, adc, status)

    def _sequence(self, seq: int) -> None:
        last, self._last_seq = self._last_seq, seq
        if last is None:
            return
        step = (seq - last) % SEQ_MODULO
        if step == 1:
            return
        if 1 < step <= SEQ_MODULO // 2:
            self.stats.gaps += 1
            self.stats.gap_frames += step - 1
        else:  # backwards (or repeated): the board was reset and counts from 0 again
            self.stats.restarts += 1
