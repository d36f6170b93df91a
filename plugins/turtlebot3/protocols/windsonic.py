"""The Gill WindSonic's ASCII polar message (its default output), parsed from a byte stream.

From Gill Instruments, *WindSonic User Manual*, doc. 1405-PS-0019 (issue 25, Feb 2017 and
issue 28, Nov 2019), §9.1 "Gill format – Polar, Continuous (default format)"::

    <STX>Q,229,002.74,M,00,<ETX>16<CR><LF>

=================  ==========================================================================
``<STX>``          start of string, ASCII 2
``Q``              unit identifier (node address), default ``Q``; configurable ``A``…``Z``
``229``            wind direction in degrees, 0…359, with respect to the WindSonic's North
                   marker: the direction the wind comes **from** (wind from N reads 0, from E
                   90, §9.1 figure). Blank while the speed is below the minimum direction
                   velocity (``K50`` = 0.05 m/s by default) in comma-separated mode
                   (``Q,,000.03,M,00,``); in fixed-field mode it repeats the last valid value.
                   §5 also lists a wrap-around mode giving 0…539; we accept that and reduce it
                   modulo 360.
``002.74``         wind speed in the measurement plane, 0.01 resolution
``M``              units: ``M`` m/s (default), ``N`` knots, ``P`` mph, ``K`` km/h, ``F`` ft/min
``00``             status code, §11.5: ``00`` OK (sufficient samples in the average period);
                   ``01`` axis 1 failed, ``02`` axis 2 failed, ``04`` both axes failed
                   (insufficient samples: a blocked path, rain, ice); ``08`` NVM error, ``09``
                   ROM error (the instrument's own memory checksums failed). ``A``/``V`` are
                   the NMEA formats' codes, not this one's.
``<ETX>``          end of string, ASCII 3
``16``             checksum: the exclusive-OR of the bytes between (not including) STX and
                   ETX, two hex digits
``<CR><LF>``       terminator (``L1``; ``L2`` sends CR only)
=================  ==========================================================================

The output rate is 0.25…4 Hz (1 Hz default), the baud rate 2400…38400 (9600 default, 8N1),
§5. Status ``01``/``02``/``04`` drops the frame as :attr:`~.stream.DropReason.STATUS` (no
valid measurement), ``08``/``09`` as :attr:`~.stream.DropReason.DEVICE_ERROR` (the instrument
is faulty); any other non-zero code as ``status`` too.

Checked against the manual: the §9.1 example's checksum (``16``) is the XOR of its body, and a
real capture seen in public code, ``<STX>Q,194,000.04,N,00,<ETX>15``, is consistent. The
manual's calm-wind examples (``Q,,000.03,M,00,1C`` and similar under the ``K`` command) are
illustrations whose printed checksums do not match their text; the tests use recomputed ones.

Standard library only, Python ≥ 3.8 (shared with the robot-side node).
"""

from __future__ import annotations

import re
from typing import List, NamedTuple, Optional

from .stream import DropReason, ParserStats, xor_checksum

__all__ = ["STATUS_TEXT", "UNITS_TO_MPS", "WindSonicFrame", "WindSonicParser",
           "encode_windsonic"]

STX, ETX, CR, LF = 0x02, 0x03, 0x0D, 0x0A

#: unit letter → metres per second per unit (§9.1)
UNITS_TO_MPS = {"M": 1.0, "N": 1852.0 / 3600.0, "P": 0.44704, "K": 1.0 / 3.6, "F": 0.00508}

#: status code → meaning (§11.5)
STATUS_TEXT = {"00": "OK", "01": "axis 1 failed", "02": "axis 2 failed",
               "04": "axis 1 and 2 failed", "08": "NVM error (NVM checksum failed)",
               "09": "ROM error (ROM checksum failed)"}
_DEVICE_ERRORS = ("08", "09")

#: the longest body we wait for (the message is ~20 bytes): beyond it the bytes are garbage
MAX_BODY_BYTES = 64

_HEX = b"0123456789abcdefABCDEF"
_SPEED = re.compile(r"^\d{1,4}(\.\d{1,3})?$")
_DIRECTION = re.compile(r"^\d{1,3}$")
_STATUS = re.compile(r"^\d\d$")


class WindSonicFrame(NamedTuple):
    """One valid polar message."""

    #: the unit identifier (node address), ``Q`` by default
    unit_id: str
    #: where the wind comes from, degrees clockwise from the North marker, 0…359; None below
    #: the minimum direction velocity (the instrument sends no direction)
    direction_deg: Optional[int]
    #: the speed as sent, in ``units``
    speed: float
    #: the units letter (``M``, ``N``, ``P``, ``K``, ``F``)
    units: str
    #: the speed in m/s
    speed_mps: float
    #: the status code as sent (``"00"`` for every valid frame)
    status: str


def encode_windsonic(direction_deg: Optional[int], speed: float, units: str = "M",
                     status: str = "00", unit_id: str = "Q") -> bytes:
    """The bytes the instrument sends for one measurement (with CR LF): fixtures, rigs."""
    direction = "" if direction_deg is None else "%03d" % direction_deg
    body = ("%s,%s,%06.2f,%s,%s," % (unit_id, direction, speed, units, status)).encode("ascii")
    return b"\x02" + body + b"\x03" + ("%02X" % xor_checksum(body)).encode("ascii") + b"\r\n"


class WindSonicParser:
    """A streaming parser: ``feed(chunk)`` returns the valid frames the chunk completed.

    Frames may be split at any byte; the result and the counters do not depend on where.
    Bytes other than CR/LF outside a frame count as one ``garbage`` drop per run; a frame
    interrupted by a new STX or a line end, or missing its checksum digits, is ``truncated``;
    :meth:`flush` counts a frame left unfinished when the stream ends.
    """

    def __init__(self) -> None:
        self.stats = ParserStats()
        self._body = bytearray()
        self._check = bytearray()
        self._state = 0  # 0: between frames, 1: in a body, 2: in the checksum
        self._junk = False  # inside a run of garbage bytes (already counted)

    def feed(self, data: bytes) -> List[WindSonicFrame]:
        frames = []  # type: List[WindSonicFrame]
        for byte in bytearray(data):
            self._byte(byte, frames)
        return frames

    def flush(self) -> None:
        """The stream ended: an unfinished frame is counted as truncated."""
        if self._state:
            self.stats.drop(DropReason.TRUNCATED)
        self._state, self._junk = 0, False

    def _start(self) -> None:
        self._state, self._junk = 1, False
        del self._body[:]
        del self._check[:]

    def _byte(self, byte: int, frames: List[WindSonicFrame]) -> None:
        if self._state == 0:
            if byte == STX:
                self._start()
            elif byte not in (CR, LF) and not self._junk:
                self._junk = True
                self.stats.drop(DropReason.GARBAGE)
        elif self._state == 1:
            if byte == ETX:
                self._state = 2
            elif byte == STX:
                self.stats.drop(DropReason.TRUNCATED)
                self._start()
            elif byte in (CR, LF):
                self.stats.drop(DropReason.TRUNCATED)
                self._state = 0
            elif len(self._body) >= MAX_BODY_BYTES:
                self.stats.drop(DropReason.GARBAGE)
                self._state, self._junk = 0, True
            else:
                self._body.append(byte)
        else:
            if byte in _HEX:
                self._check.append(byte)
                if len(self._check) == 2:
                    self._state = 0
                    frame = self._validate(bytes(self._body), bytes(self._check))
                    if frame is not None:
                        self.stats.frames += 1
                        frames.append(frame)
            else:  # the checksum digits are missing: the frame was cut short
                self.stats.drop(DropReason.TRUNCATED)
                self._state = 0
                self._byte(byte, frames)

    def _validate(self, body: bytes, check: bytes) -> Optional[WindSonicFrame]:
        if int(check, 16) != xor_checksum(body):
            self.stats.drop(DropReason.CHECKSUM)
            return None
        try:
            fields = [f.strip() for f in body.decode("ascii").split(",")]
        except UnicodeDecodeError:
            fields = []
        if len(fields) == 6 and fields[5] == "":
            fields = fields[:5]  # the message ends with a comma before ETX
        if len(fields) != 5:
            self.stats.drop(DropReason.MALFORMED)
            return None
        unit_id, direction, speed, units, status = fields
        valid = (len(unit_id) == 1 and unit_id.isalpha() and unit_id.isupper()
                 and (direction == "" or (_DIRECTION.match(direction) is not None
                                          and int(direction) <= 539))
                 and _SPEED.match(speed) is not None and units in UNITS_TO_MPS
                 and _STATUS.match(status) is not None)
        if not valid:
            self.stats.drop(DropReason.MALFORMED)
            return None
        if status != "00":
            self.stats.last_status = status
            self.stats.drop(DropReason.DEVICE_ERROR if status in _DEVICE_ERRORS
                            else DropReason.STATUS)
            return None
        value = float(speed)
        return WindSonicFrame(unit_id, None if direction == "" else int(direction) % 360, value,
                              units, value * UNITS_TO_MPS[units], status)
