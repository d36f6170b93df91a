"""OpenPIV ``.txt`` / ``.vec``: whitespace-separated ``x y u v [flags|mask|sig2noise] [mask]`` rows.

OpenPIV writes no units: coordinates are in pixels and velocities in px/frame unless it was
asked to scale them (then set ``length_scale`` and ``velocity_scale``). An optional ``#`` header
line names the columns (newer OpenPIV: ``# x y u v flags mask``). Without one, a fifth column of
only 0/1 is read as OpenPIV's mask (1 = invalid), and any other fifth column as a
signal-to-noise ratio (invalid where ≤ 0); a sixth column is the mask. NaN vectors are invalid.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import PivFileError
from .raw import RawFrame, grid_from_points
from .text import data_block, is_number, parse_table, read_text, split_row

__all__ = ["read_openpiv"]

_INVALID_IF_NONZERO = ("flags", "mask", "outlier", "outliers")
_INVALID_IF_NOT_POSITIVE = ("sig2noise", "s2n", "snr", "chc", "valid", "isvalid")


def read_openpiv(path: Path) -> list[RawFrame]:
    text = read_text(path)
    names: list[str] | None = None
    start = 0
    for k, line in enumerate(text[:65536].splitlines()):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            tokens = split_row(s.lstrip("#"))
            if len(tokens) >= 4 and not is_number(tokens[0]):
                names = [t.lower() for t in tokens]
            start = k + 1
            continue
        break
    data = parse_table(path, data_block(text, start), start + 1, min_columns=4)
    if data.shape[1] > 6:
        raise PivFileError(path, f"expected 4 to 6 columns (x y u v [flags|mask|sig2noise] "
                                 f"[mask]), found {data.shape[1]}", line=start + 1)
    if names is None or len(names) != data.shape[1]:
        names = ["x", "y", "u", "v"]
        if data.shape[1] >= 5:
            binary = np.isin(data[:, 4], (0.0, 1.0)).all()
            names.append("mask" if binary and data.shape[1] == 5 else
                         "flags" if binary else "sig2noise")
        if data.shape[1] == 6:
            names.append("mask")
    cols = {n: data[:, k] for k, n in enumerate(names)}
    gx, gy, grid = grid_from_points(path, data[:, 0], data[:, 1], cols)
    valid = np.ones(grid["u"].shape, bool)
    scalars = {}
    for n in names[4:]:
        if n in _INVALID_IF_NONZERO:
            valid &= grid[n] == 0
        elif n in _INVALID_IF_NOT_POSITIVE:
            valid &= grid[n] > 0
        scalars[n] = grid[n]
    return [RawFrame(path, gx, gy, grid["u"], grid["v"], valid, "px", "px/frame", scalars,
                     attrs={"software": "OpenPIV", "columns": names})]

