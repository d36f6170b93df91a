"""``hardware calibrate-mq3``: the MQ-3's baseline in clean air and its gain against a reference.

1. Clean air for ``--clean-air-s`` (30 s): the baseline is the median of the valid readings
   (robust to the odd spike), the noise their standard deviation.
2. With ``--reference-ppm X``: the operator exposes the sensor to a reference of X ppm (a
   calibration gas, or a headspace of known ethanol concentration) and presses Enter; after
   ``--settle-s`` (the MQ-3 needs ~10 s to respond) the median over ``--reference-s`` gives
   gain = (reference − baseline) / X counts per ppm.
3. The result is written atomically to ``--out`` (:mod:`.calibration`), which
   ``sensor@sensors.chemical=mq3_serial sensors.chemical.calibration=FILE`` reads.

Let the module preheat first (the sketch reports status 1 while it warms up; those frames are
dropped).
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import sys
from pathlib import Path
from typing import TextIO

from .calibration import MQ3Calibration, write_calibration
from .protocols import MQ3Frame, MQ3Parser
from .serial_link import DeviceError, open_serial
from .sampling import collect

__all__ = ["add_arguments", "calibrate", "run"]

BY = "hardware calibrate-mq3"
MIN_FRAMES = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", default="/dev/oslkit-mq3",
                        help="the MQ-3 reader's port (default: the udev name /dev/oslkit-mq3)")
    parser.add_argument("--baud", type=int, default=115200)
    parser.add_argument("--clean-air-s", type=float, default=30.0,
                        help="seconds of clean air for the baseline (default 30)")
    parser.add_argument("--reference-ppm", type=float, default=None,
                        help="the reference's concentration (ppm); without it only the baseline")
    parser.add_argument("--reference-s", type=float, default=30.0,
                        help="seconds of the reference for the gain (default 30)")
    parser.add_argument("--settle-s", type=float, default=10.0,
                        help="seconds to wait after Enter before measuring the reference")
    parser.add_argument("--out", type=Path, default=Path("mq3_calibration.yaml"),
                        help="the calibration file to write (default mq3_calibration.yaml)")


def _median(frames: list[MQ3Frame], what: str, seconds: float, parser: MQ3Parser,
            port: str) -> tuple[float, float, int]:
    counts = [f.adc_counts for f in frames]
    if len(counts) < MIN_FRAMES:
        raise DeviceError(f"only {len(counts)} valid MQ-3 frames from {port} in {seconds:g} s of "
                          f"{what} (at least {MIN_FRAMES} needed; counters: {parser.stats}); "
                          f"check the port, the baud rate and that the sensor has warmed up")
    return (float(statistics.median(counts)),
            float(statistics.pstdev(counts)) if len(counts) > 1 else 0.0, len(counts))


def calibrate(args: argparse.Namespace, out: TextIO, stdin: TextIO) -> MQ3Calibration:
    """Run the procedure on an open port; returns the calibration (not yet written)."""
    for name in ("clean_air_s", "reference_s", "settle_s"):
        if getattr(args, name) < 0:
            raise DeviceError(f"--{name.replace('_', '-')} must be ≥ 0 s")
    if args.reference_ppm is not None and not args.reference_ppm > 0:
        raise DeviceError(f"--reference-ppm must be > 0; got {args.reference_ppm:g}")
    ser = open_serial(args.port, args.baud, device="MQ-3", by=BY)
    parser = MQ3Parser()
    try:
        out.write(f"measuring clean air on {args.port} for {args.clean_air_s:g} s …\n")
        out.flush()
        base, noise, n_base = _median(collect(ser, parser, args.clean_air_s, "MQ-3", args.port),
                                      "clean air", args.clean_air_s, parser, args.port)
        out.write(f"baseline {base:.1f} counts (σ {noise:.2f}, {n_base} readings)\n")
        cal = MQ3Calibration(baseline_counts=base, baseline_std_counts=noise,
                             samples={"clean_air": n_base}, port=args.port)
        if args.reference_ppm is not None:
            out.write(f"expose the sensor to the {args.reference_ppm:g} ppm reference, then "
                      f"press Enter\n")
            out.flush()
            stdin.readline()
            ser.reset_input_buffer()  # what arrived while we waited is clean air
            collect(ser, parser, args.settle_s, "MQ-3", args.port)  # the sensor responds
            ref, _, n_ref = _median(collect(ser, parser, args.reference_s, "MQ-3", args.port),
                                    "reference", args.reference_s, parser, args.port)
            if not ref > base:
                raise DeviceError(f"the reference reads {ref:.1f} counts, not above the baseline "
                                  f"{base:.1f}: the sensor did not see the reference")
            cal.gain_counts_per_ppm = (ref - base) / args.reference_ppm
            cal.reference_ppm = float(args.reference_ppm)
            cal.reference_counts = ref
            cal.samples["reference"] = n_ref
            out.write(f"reference {ref:.1f} counts ({n_ref} readings): gain "
                      f"{cal.gain_counts_per_ppm:.4g} counts/ppm\n")
    finally:
        ser.close()
    cal.written = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return cal


def run(args: argparse.Namespace, out: TextIO) -> int:
    cal = calibrate(args, out, sys.stdin)
    write_calibration(args.out, cal)
    out.write(f"wrote {args.out}; use it with sensor@sensors.chemical=mq3_serial "
              f"sensors.chemical.calibration={Path(args.out).resolve()}\n")
    return 0
