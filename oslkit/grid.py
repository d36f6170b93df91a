"""Nearest-cell sampling of gridded frames, shared by every grid-based plume source.

A robot at (x, y) reads the cell whose centre is nearest (the paper's robot reads the PIV cell it
is in); positions beyond the grid read the edge cell. All lookups are single fancy-index gathers
over the batch.
"""

from __future__ import annotations

import numpy as np

from .interfaces import PlumeSource
from .types import SearchArea, VectorFrames

__all__ = ["FramePlume", "GridIndex"]


class GridIndex:
    """Maps map positions to (row, column) indices of a regular grid."""

    def __init__(self, x: np.ndarray, y: np.ndarray) -> None:
        self.x0, self.y0 = float(x[0]), float(y[0])
        self.dx = float(x[1] - x[0]) if len(x) > 1 else 1.0
        self.dy = float(y[1] - y[0]) if len(y) > 1 else 1.0
        self.nx, self.ny = len(x), len(y)

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(iy, ix) integer indices (B,) of the cells nearest to positions (B, 2)."""
        ix = np.rint((xy[..., 0] - self.x0) / self.dx).astype(np.intp)
        iy = np.rint((xy[..., 1] - self.y0) / self.dy).astype(np.intp)
        np.clip(ix, 0, self.nx - 1, out=ix)
        np.clip(iy, 0, self.ny - 1, out=iy)
        return iy, ix

    _OFFSETS = np.array([-1, 0, 1], dtype=np.intp)

    def neighborhood_cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(iy, ix) index arrays (B, 3, 3) of each position's cell and its 8 neighbours."""
        iy, ix = self.cells(xy)
        iy3 = np.clip(iy[:, None, None] + self._OFFSETS[None, :, None], 0, self.ny - 1)
        ix3 = np.clip(ix[:, None, None] + self._OFFSETS[None, None, :], 0, self.nx - 1)
        return np.broadcast_to(iy3, (len(iy), 3, 3)), np.broadcast_to(ix3, (len(ix), 3, 3))


class FramePlume(PlumeSource):
    """A plume source that replays gridded frames: concentration (T, ny, nx) and a wind
    :class:`VectorFrames`. Step k reads frame k mod T. Subclasses load or generate the frames
    in :meth:`_load` (called on first use, so ``area`` stays cheap)."""

    _frames: tuple[np.ndarray, VectorFrames, np.ndarray] | None = None

    def _load(self) -> tuple[np.ndarray, VectorFrames]:
        """Return (concentration (T, ny, nx) float32, wind frames on the same grid)."""
        raise NotImplementedError

    def _ensure(self) -> tuple[np.ndarray, VectorFrames, np.ndarray]:
        if self._frames is None:
            conc, wind = self._load()
            self._index = GridIndex(wind.x, wind.y)
            self._scale = float(np.max(conc)) if conc.size and np.max(conc) > 0 else 1.0
            self._frames = (conc, wind, np.stack([wind.u, wind.v], axis=-1))
        return self._frames

    @property
    def concentration_frames(self) -> np.ndarray:
        return self._ensure()[0]

    @property
    def wind_frames(self) -> VectorFrames:
        return self._ensure()[1]

    @property
    def cell_size(self) -> float:
        self._ensure()
        return self._index.dx

    @property
    def concentration_scale(self) -> float:
        self._ensure()
        return self._scale

    def concentration(self, xy: np.ndarray, step: int) -> np.ndarray:
        conc = self._ensure()[0]
        iy, ix = self._index.cells(xy)
        return conc[step % len(conc)][iy, ix].astype(np.float64)

    def neighborhood(self, xy: np.ndarray, step: int) -> np.ndarray:
        conc = self._ensure()[0]
        iy, ix = self._index.neighborhood_cells(xy)
        return conc[step % len(conc)][iy, ix].astype(np.float64)

    def wind(self, xy: np.ndarray, step: int) -> np.ndarray:
        _, _, uv = self._ensure()
        iy, ix = self._index.cells(xy)
        return uv[step % len(uv)][iy, ix].astype(np.float64)

    def concentration_map(self, step: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        conc, wind, _ = self._ensure()
        field = conc.mean(axis=0) if step < 0 else conc[step % len(conc)]
        return wind.x, wind.y, field


def area_of(frames: VectorFrames, source_xy: tuple[float, float], unit_m: float) -> SearchArea:
    """The search area spanned by a grid's cell centres."""
    return SearchArea(float(frames.x[0]), float(frames.x[-1]), float(frames.y[0]),
                      float(frames.y[-1]), source_xy[0], source_xy[1], unit_m)
