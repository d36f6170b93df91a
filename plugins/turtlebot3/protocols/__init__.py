"""Device protocols of the robot's serial sensors: one streaming parser per device.

This subpackage is shared by the PC-side serial sensors (``mq3_serial``, ``windsonic_serial``),
the tests and the robot-side ROS node, which runs on the robot's own Python (3.8 on Ubuntu
20.04 + Noetic). So it uses **the standard library only** and nothing newer than Python 3.8
(checked by ``vermin`` in ``tests/turtlebot3/test_vermin.py``); it must not import oslkit,
numpy or pyserial.

* :mod:`.windsonic`: the Gill WindSonic's ASCII polar format
  (``<STX>Q,229,002.74,M,00,<ETX>16``);
* :mod:`.mq3`: the MQ-3 reader sketch's line protocol (``$MQ3,<seq>,<adc>,<status>*<cc>``);
* :mod:`.stream`: what both share: XOR checksums and the per-reason drop counters.

Every parser takes arbitrary chunks of bytes (``parser.feed(chunk)``) and returns the valid
frames completed by that chunk. A frame with a bad checksum, cut short, garbage between
frames, a malformed field, a non-zero status or a device-reported error is counted by reason
in ``parser.stats`` and dropped: it never becomes a reading.
"""

from .mq3 import MQ3Frame, MQ3Parser, encode_mq3
from .stream import DropReason, ParserStats, xor_checksum
from .windsonic import WindSonicFrame, WindSonicParser, encode_windsonic

__all__ = ["DropReason", "MQ3Frame", "MQ3Parser", "ParserStats", "WindSonicFrame",
           "WindSonicParser", "encode_mq3", "encode_windsonic", "xor_checksum"]
