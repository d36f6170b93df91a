"""``filament``: a dynamic filament plume after Farrell et al. (2002), as a plume source.

The model (:mod:`.model`) lives in the unflipped map frame; this class answers the loop's
queries, mirroring positions and the wind across the x-axis when ``flip`` is set, so the
flipped field is the unflipped one mirrored exactly (bit for bit). Concentration sums are in
:mod:`.kernels`. The model and its parameters are documented in ``docs/filament.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oslkit.grid import mean_of_nine
from oslkit.interfaces import PlumeSource
from oslkit.types import SearchArea

from .config import FilamentConfig
from .kernels import grid_concentration, neighborhood_concentration, point_concentration
from .model import _GAUSS3, FilamentModel

__all__ = ["FilamentPlumeSource", "Filaments"]

#: concentration_map's grid: at most this many points per axis
_MAP_POINTS = 401


@dataclass(frozen=True)
class Filaments:
    """The filaments at one step in the map frame (after ``flip``), oldest first.

    Attributes:
        ids: (F,) release numbers. xy: (F, 2) centres, map units. radius_m: (F,) radii r, m.
    """

    ids: np.ndarray
    xy: np.ndarray
    radius_m: np.ndarray


class FilamentPlumeSource(PlumeSource):
    """Filaments released at the source, carried by a meandering wind, growing by diffusion;
    the concentration anywhere is the sum of their Gaussian contributions. Deterministic for
    ``seed``: any step reads the same field whatever was asked before."""

    environment_description = "an open area with a meandering wind"

    Config = FilamentConfig

    def __init__(self, config: FilamentConfig, context) -> None:
        super().__init__(config, context)
        self._model: FilamentModel | None = None  # built on first use: ``area`` stays cheap

    # ------------------------------------------------------------------ properties
    @property
    def model(self) -> FilamentModel:
        """The underlying model (unflipped frame)."""
        if self._model is None:
            self._model = FilamentModel(self.config, self.context.dt_s)
        return self._model

    @property
    def area(self) -> SearchArea:
        return self.config.search_area()

    @property
    def cell_size(self) -> float:
        return float(self.config.cell_size)

    @property
    def concentration_scale(self) -> float:
        """``config.concentration_scale``, or (0) the peak of one filament at release,
        Q / ((2π)^(3/2) r(0)³)."""
        c = self.config
        if c.concentration_scale > 0:
            return float(c.concentration_scale)
        return c.filament_amount / (_GAUSS3 * c.initial_radius_m ** 3)

    # ------------------------------------------------------------------ queries
    def _model_xy(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"positions must have shape (B, 2); got {xy.shape}")
        # mirroring is a sign change: exact, so the flipped field is the mirror bit for bit
        return xy[:, 0], (-xy[:, 1] if self.config.flip else xy[:, 1])

    def concentration(self, xy: np.ndarray, step: int) -> np.ndarray:
        px, py = self._model_xy(xy)
        return point_concentration(px, py, self.model.snapshot(int(step)))

    def neighborhood(self, xy: np.ndarray, step: int) -> np.ndarray:
        px, py = self._model_xy(xy)
        nb = neighborhood_concentration(px, py, self.cell_size, self.model.snapshot(int(step)))
        # axis 1 runs along the map's y; mirrored, the model's rows come in reverse order
        return np.ascontiguousarray(nb[:, ::-1, :]) if self.config.flip else nb

    def neighborhood_with_mean(self, xy: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        nb = self.neighborhood(xy, step)
        # mean_of_nine is nb.mean(axis=(1, 2)) bit for bit, in five whole-batch adds
        return nb, mean_of_nine(nb.reshape(len(nb), 9).T)

    def wind(self, xy: np.ndarray, step: int) -> np.ndarray:
        px, py = self._model_xy(xy)
        uv = self.model.wind_mps(np.stack([px, py], axis=1), int(step))
        if self.config.flip:
            uv[:, 1] = -uv[:, 1]
        return uv

    def wind_with_speed(self, xy: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        uv = self.wind(xy, step)
        return uv, np.hypot(uv[:, 0], uv[:, 1])

    def filaments(self, step: int) -> Filaments:
        """The filaments at ``step`` in the map frame (for tests, plots and analysis)."""
        snap = self.model.snapshot(int(step))
        y = -snap.y if self.config.flip else snap.y
        return Filaments(snap.ids.copy(), np.stack([snap.x, y], axis=1), np.sqrt(snap.r2_m2))

    def concentration_map(self, step: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, c (ny, nx)) on a grid of about ``cell_size`` spacing (≤ 401 points an axis):
        the field at ``step``, or for ``step`` < 0 its mean over the first ``map_average_s``."""
        a, c = self.area, self.config
        nx = min(_MAP_POINTS, int(round((a.x_max - a.x_min) / c.cell_size)) + 1)
        ny = min(_MAP_POINTS, int(round((a.y_max - a.y_min) / c.cell_size)) + 1)
        x = np.linspace(a.x_min, a.x_max, max(nx, 2))
        y = np.linspace(a.y_min, a.y_max, max(ny, 2))
        model_y = -y if c.flip else y
        if step >= 0:
            snaps = [self.model.snapshot(int(step))]
        else:
            n = max(1, math.ceil(c.map_average_s / self.context.dt_s - 1e-9))
            snaps = [self.model.snapshot(k) for k in range(n)]
        return x, y, grid_concentration(x, model_y, snaps, weight=1.0 / len(snaps))
