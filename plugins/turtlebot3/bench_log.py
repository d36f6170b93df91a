"""``hardware log``: a serial sensor's readings as CSV, and its drop counters at the end.

``python -m oslkit hardware log --device mq3 --port /dev/oslkit-mq3 --duration-s 60 --out
mq3.csv`` writes one row per valid frame (``time_s`` since the start, then the frame's fields)
to ``--out`` (or stdout), and prints the counters (valid frames, drops by reason, sequence gaps)
at the end or on Ctrl-C.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from .protocols import MQ3Frame, MQ3Parser, WindSonicFrame, WindSonicParser
from .sampling import collect
from .serial_link import DeviceError, open_serial

__all__ = ["add_arguments", "run"]

#: device → (its name in words, parser, frame type, default port, default baud rate)
DEVICES: dict[str, tuple[str, Any, Any, str, int]] = {
    "mq3": ("MQ-3", MQ3Parser, MQ3Frame, "/dev/oslkit-mq3", 115200),
    "windsonic": ("WindSonic", WindSonicParser, WindSonicFrame, "/dev/oslkit-windsonic", 9600),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", choices=sorted(DEVICES), required=True)
    parser.add_argument("--port", default=None, help="default: the device's udev name")
    parser.add_argument("--baud", type=int, default=None,
                        help="default: 115200 (mq3), 9600 (windsonic)")
    parser.add_argument("--duration-s", type=float, default=10.0,
                        help="how long to log (default 10 s)")
    parser.add_argument("--out", type=Path, default=None, help="a CSV file (default: stdout)")


def run(args: argparse.Namespace, out: TextIO) -> int:
    device, parser_cls, frame_cls, port, baud = DEVICES[args.device]
    port, baud = args.port or port, args.baud or baud
    if args.duration_s < 0:
        raise DeviceError(f"--duration-s must be ≥ 0; got {args.duration_s:g}")
    ser = open_serial(port, baud, device=device, by="hardware log")
    parser = parser_cls()
    sink = open(args.out, "w", newline="", encoding="utf-8") if args.out else out
    writer = csv.writer(sink)
    writer.writerow(["time_s", *frame_cls._fields])
    start = time.monotonic()

    def row(frame: Any) -> None:
        writer.writerow([f"{time.monotonic() - start:.3f}",
                         *("" if v is None else v for v in frame)])

    try:
        collect(ser, parser, args.duration_s, device, port, on_frame=row)
    except KeyboardInterrupt:
        pass
    finally:
        ser.close()
        if args.out:
            sink.close()
    sys.stderr.write(f"{device} on {port}: {parser.stats}\n")
    if args.out:
        out.write(f"wrote {args.out}\n")
    return 0
