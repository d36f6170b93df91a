"""``python -m oslkit piv …``: inspect and convert measured PIV files.

* ``piv info INPUT…``: read the input(s) and print a summary.
* ``piv convert INPUT… -o OUT.npz``: convert to oslkit's ``.npz`` layout (or ``OUT.nc`` for the
  netCDF layout) and print the summary: shape, spacing, valid fraction, speed percentiles.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence, TextIO

import numpy as np

from .detect import SUPPORTED, PivFormat
from .errors import PivError
from .layouts import write_netcdf, write_npz
from .series import LoadOptions, PivSeries, read_series
from .units import Calibration

__all__ = ["main", "summary"]

PERCENTILES = (5, 25, 50, 75, 95, 99)


def summary(series: PivSeries) -> str:
    """A human-readable summary of a series (several lines)."""
    f = series.frames
    dx, dy = f.spacing
    unit = series.length_unit or "unstated units"
    speed = f.speed()[f.valid]
    per_frame = f.valid.reshape(f.n_frames, -1).mean(axis=1)
    files = list(dict.fromkeys(series.files))  # unique, in order (a file may hold many frames)
    lines = [
        f"files:          {len(files)} ({files[0]}" + (f" … {files[-1]})" if len(files) > 1 else ")"),
        f"format:         {f.metadata.get('format')} ({f.metadata.get('software', '')})",
        f"frames:         {f.n_frames}",
        f"shape:          {f.n_frames} × {len(f.y)} × {len(f.x)} (T × ny × nx)",
        f"spacing:        dx = {dx:.6g} {unit}, dy = {dy:.6g} {unit}",
        f"extent:         x {f.x[0]:.6g} … {f.x[-1]:.6g}, y {f.y[0]:.6g} … {f.y[-1]:.6g} {unit} "
        f"(cell centres)",
        f"units:          lengths {unit}, velocities {f.velocity_unit} ({f.metadata.get('units')})",
        f"valid fraction: {series.valid_fraction:.4f} (per frame {per_frame.min():.4f} … "
        f"{per_frame.max():.4f})",
    ]
    if speed.size:
        pcts = np.percentile(speed, PERCENTILES)
        lines.append("speed |V|:      " + ", ".join(f"p{p} {v:.4g}" for p, v in zip(PERCENTILES, pcts))
                     + f", max {speed.max():.4g} {f.velocity_unit}")
    if series.scalars:
        lines.append(f"scalar fields:  {', '.join(sorted(series.scalars))}")
    return "\n".join(lines) + "\n"


def _parser() -> argparse.ArgumentParser:
    formats = "\n".join(f"  {f.value:<10} {text}" for f, text in SUPPORTED.items())
    parser = argparse.ArgumentParser(
        prog="python -m oslkit piv", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Inspect and convert measured PIV files.",
        epilog=f"Formats (detected from the content unless --format is given):\n{formats}")
    sub = parser.add_subparsers(dest="action", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("inputs", nargs="+", metavar="INPUT",
                        help="PIV files, folders or globs (frames in natural order)")
    common.add_argument("--format", default="auto", choices=[f.value for f in PivFormat])
    common.add_argument("--pixel-size-mm", type=float, default=0.0,
                        help="mm per pixel, for files in pixels")
    common.add_argument("--length-scale", type=float, default=0.0,
                        help="metres per file length unit (overrides the file's unit)")
    common.add_argument("--time-step-s", type=float, default=0.0,
                        help="time between the images of a pair, for px/frame velocities")
    common.add_argument("--velocity-scale", type=float, default=0.0,
                        help="m/s per file velocity unit (overrides the file's unit)")
    common.add_argument("--davis-choice", type=int, default=-1,
                        help="DaVis .vc7: -1 = the active vector choice, 0-3 = that peak")
    common.add_argument("--skip-invalid-frames", action="store_true",
                        help="drop frames without a valid vector instead of failing")
    sub.add_parser("info", parents=[common], help="print a summary of the input")
    conv = sub.add_parser("convert", parents=[common],
                          help="convert to the .npz layout (or .nc: netCDF) and print a summary")
    conv.add_argument("-o", "--output", required=True, type=Path,
                      help="output file: .npz (NumPy layout) or .nc (netCDF layout)")
    conv.add_argument("--compress", action="store_true", help="compress the .npz")
    return parser


def main(argv: Sequence[str], out: TextIO | None = None) -> int:
    """Entry point of the ``piv`` command; returns the exit status."""
    out = out or sys.stdout
    args = _parser().parse_args(list(argv))
    try:
        cal = Calibration(args.pixel_size_mm, args.length_scale, args.time_step_s,
                          args.velocity_scale)
    except ValueError as exc:
        raise PivError(str(exc)) from None
    options = LoadOptions(PivFormat(args.format), cal, args.davis_choice, args.skip_invalid_frames)
    series = read_series(args.inputs, options)
    if args.action == "convert":
        suffix = args.output.suffix.lower()
        if suffix not in (".npz", ".nc"):
            raise PivError(f"{args.output}: the output must end in .npz (NumPy layout) or .nc "
                           f"(netCDF layout)")
        try:
            if suffix == ".npz":
                write_npz(args.output, series.frames, series.scalars, series.attrs, args.compress)
            else:
                write_netcdf(args.output, series.frames, series.scalars, series.attrs)
        except OSError as exc:
            raise PivError(f"{args.output}: cannot write ({exc.strerror or exc})") from None
        out.write(f"wrote {args.output}\n")
    out.write(summary(series))
    return 0
