"""One frame as a file holds it, before units are calibrated: :class:`RawFrame`.

Every format reader returns a list of RawFrames whose ``x`` and ``y`` ascend (readers reverse
rows or columns stored the other way; the vector components keep their sign, as they refer to
the same axes). :func:`grid_from_points` turns the point lists of the text formats into a grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PivFileError

__all__ = ["RawFrame", "grid_from_points", "check_regular"]


@dataclass
class RawFrame:
    """A frame in the file's own units.

    Attributes:
        x, y: (nx,), (ny,) ascending cell-centre coordinates in ``length_unit``.
        u, v: (ny, nx) velocity components in ``velocity_unit``; 0 where invalid.
        valid: (ny, nx) bool.
        length_unit: ``"m"``, ``"cm"``, ``"mm"``, ``"um"``, ``"px"`` or ``""`` (not stated).
        velocity_unit: ``"m/s"``, ``"cm/s"``, ``"mm/s"``, ``"px/frame"`` (a displacement per
            image pair), ``"px/s"`` or ``""`` (not stated).
        scalars: other per-vector fields by name (peak ratio, CHC, a concentration ``c``, …).
        pixel_size_m: metres per pixel, where the file states it.
        time_step_s: the time between the two images of a pair, where the file states it.
        frame_dt_s: the time between consecutive frames, where the file states it.
        attrs: other metadata (source position, map extent, software, …).
    """

    path: Path
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    length_unit: str = ""
    velocity_unit: str = ""
    scalars: dict[str, np.ndarray] = field(default_factory=dict)
    pixel_size_m: float | None = None
    time_step_s: float | None = None
    frame_dt_s: float | None = None
    attrs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        ok = np.isfinite(self.u) & np.isfinite(self.v)
        self.valid = np.asarray(self.valid, bool) & ok
        # invalid vectors carry no velocity, whatever the file wrote there
        self.u = np.where(self.valid, self.u, 0.0)
        self.v = np.where(self.valid, self.v, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return (len(self.y), len(self.x))

    def ascending(self) -> "RawFrame":
        """The same frame with x and y ascending (reversing descending axes)."""
        sx = slice(None, None, -1) if len(self.x) > 1 and self.x[1] < self.x[0] else slice(None)
        sy = slice(None, None, -1) if len(self.y) > 1 and self.y[1] < self.y[0] else slice(None)
        if sx == slice(None) and sy == slice(None):
            return self
        return RawFrame(self.path, self.x[sx].copy(), self.y[sy].copy(), self.u[sy, sx],
                        self.v[sy, sx], self.valid[sy, sx], self.length_unit, self.velocity_unit,
                        {k: a[sy, sx] for k, a in self.scalars.items()}, self.pixel_size_m,
                        self.time_step_s, self.frame_dt_s, dict(self.attrs))


def _axis(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unique sorted coordinates, index of each value) with a tolerance for printed floats."""
    span = float(np.ptp(values)) if values.size else 0.0
    tol = max(span * 1e-7, 1e-12)
    keys = np.round(values / tol).astype(np.int64)
    uniq_keys, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return values[first], inverse


def grid_from_points(path: Path, x: np.ndarray, y: np.ndarray,
                     columns: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray,
                                                                dict[str, np.ndarray]]:
    """Arrange point data (one row per vector) on its grid.

    Returns (x (nx,), y (ny,), {name: (ny, nx)}) with x and y ascending. Raises PivFileError
    when the points do not fill a regular grid exactly once.
    """
    gx, ix = _axis(x)
    gy, iy = _axis(y)
    n = len(x)
    if len(gx) * len(gy) != n:
        raise PivFileError(path, f"the {n} vectors do not form a full grid: {len(gx)} distinct x "
                                 f"× {len(gy)} distinct y = {len(gx) * len(gy)} positions")
    flat = iy * len(gx) + ix
    if len(np.unique(flat)) != n:
        raise PivFileError(path, "some grid positions appear more than once")
    out = {}
    for name, col in columns.items():
        grid = np.empty(len(gx) * len(gy), dtype=col.dtype)
        grid[flat] = col
        out[name] = grid.reshape(len(gy), len(gx))
    check_regular(path, gx, "x")
    check_regular(path, gy, "y")
    return gx, gy, out


def check_regular(path: Path, coords: np.ndarray, name: str) -> None:
    """Raise PivFileError unless ``coords`` are evenly spaced (the grid lookups assume it)."""
    if len(coords) < 3:
        return
    d = np.diff(coords)
    if not np.allclose(d, d[0], rtol=1e-3, atol=abs(d[0]) * 1e-3):
        raise PivFileError(path, f"the {name} coordinates are not evenly spaced "
                                 f"(steps from {d.min():g} to {d.max():g})", field=name)
