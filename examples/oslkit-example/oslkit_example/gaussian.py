"""``gaussian``: an analytic, time-averaged Gaussian plume in a uniform wind along +x.

The classic Pasquill–Gifford form for a continuous point source of strength Q (g/s) released at
height H into a wind of speed U (m/s), read by a sensor at height z::

    C(s, y) = Q / (2π σy σz U) · exp(−y² / 2σy²) · [exp(−(z − H)² / 2σz²) + exp(−(z + H)² / 2σz²)]

with s the downwind distance from the source and y the crosswind offset (both in metres), the
second exponential being the reflection at the ground. The spreads grow linearly downwind,
σ = σ0 + k·s (a common near-field simplification of the Pasquill–Gifford curves). Upwind of the
source (s < 0) the field keeps the source's cross-section and decays as exp(−s² / 2σy0²), so it is
continuous and finite everywhere. There is no time dependence: every step reads the same field.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oslkit.interfaces import BuildContext, PlumeSource
from oslkit.types import SearchArea

__all__ = ["GaussianConfig", "GaussianPlumeSource"]


@dataclass
class GaussianConfig:
    """A Gaussian plume on its own search area (positions in map units of ``unit_m`` metres)."""

    x_min: float = 0.0
    x_max: float = 300.0
    y_min: float = -100.0
    y_max: float = 100.0
    source_x: float = 20.0
    source_y: float = 0.0
    #: metres per map unit (default 1 cm, like the wind tunnel)
    unit_m: float = 0.01
    #: emission rate Q (g/s); concentrations come out in g/m³
    emission_rate_gps: float = 1e-3
    #: uniform wind speed U along +x (m/s)
    wind_speed_mps: float = 0.5
    #: release height H and sensor height z above the ground (m)
    source_height_m: float = 0.0
    sensor_height_m: float = 0.0
    #: spreads at the source, σy0 and σz0 (m), and their growth dσ/ds (dimensionless)
    sigma_y0_m: float = 0.02
    sigma_z0_m: float = 0.02
    spread_y: float = 0.10
    spread_z: float = 0.05
    #: grid spacing of the 3 × 3 neighbourhood a chemical sensor reads (map units)
    cell_size: float = 2.0

    def __post_init__(self) -> None:
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError(f"the area must have x_min < x_max and y_min < y_max; got "
                             f"x {self.x_min}…{self.x_max}, y {self.y_min}…{self.y_max}")
        if not (self.x_min <= self.source_x <= self.x_max
                and self.y_min <= self.source_y <= self.y_max):
            raise ValueError(f"source ({self.source_x}, {self.source_y}) lies outside the area "
                             f"x {self.x_min}…{self.x_max}, y {self.y_min}…{self.y_max}")
        for name in ("unit_m", "emission_rate_gps", "wind_speed_mps", "sigma_y0_m",
                     "sigma_z0_m", "cell_size"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0; got {getattr(self, name)}")
        for name in ("source_height_m", "sensor_height_m", "spread_y", "spread_z"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be ≥ 0; got {getattr(self, name)}")


class GaussianPlumeSource(PlumeSource):
    """Time-averaged Gaussian plume, uniform wind (U, 0); vectorised over any batch shape."""

    Config = GaussianConfig

    def __init__(self, config: GaussianConfig, context: BuildContext) -> None:
        super().__init__(config, context)
        self._scale: float | None = None

    @property
    def area(self) -> SearchArea:
        c = self.config
        return SearchArea(c.x_min, c.x_max, c.y_min, c.y_max, c.source_x, c.source_y, c.unit_m)

    @property
    def cell_size(self) -> float:
        return self.config.cell_size

    def _field(self, s_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """C (g/m³) at downwind distance s and crosswind offset y (metres, same shapes)."""
        c = self.config
        downwind = np.maximum(s_m, 0.0)
        sy = c.sigma_y0_m + c.spread_y * downwind
        sz = c.sigma_z0_m + c.spread_z * downwind
        vertical = (np.exp(-(c.sensor_height_m - c.source_height_m) ** 2 / (2 * sz ** 2))
                    + np.exp(-(c.sensor_height_m + c.source_height_m) ** 2 / (2 * sz ** 2)))
        conc = (c.emission_rate_gps / (2 * np.pi * sy * sz * c.wind_speed_mps)
                * np.exp(-y_m ** 2 / (2 * sy ** 2)) * vertical)
        # upwind of the source: a short back-diffusion tail keeps the field continuous
        upwind = np.exp(-np.minimum(s_m, 0.0) ** 2 / (2 * c.sigma_y0_m ** 2))
        return conc * upwind

    def concentration(self, xy: np.ndarray, step: int) -> np.ndarray:
        c = self.config
        xy = np.asarray(xy, dtype=np.float64)
        s_m = (xy[..., 0] - c.source_x) * c.unit_m
        y_m = (xy[..., 1] - c.source_y) * c.unit_m
        return self._field(s_m, y_m)

    @property
    def concentration_scale(self) -> float:
        """The peak of the centreline. At the source when H = z; otherwise found on a 1-D grid
        (cached), since an elevated release touches down some way downwind."""
        if self._scale is None:
            c = self.config
            length_m = (c.x_max - c.x_min) * c.unit_m
            s = np.linspace(0.0, length_m, 4001)
            peak = float(np.max(self._field(s, np.zeros_like(s))))
            # a release so high that no plume reaches the sensor height: any positive scale
            self._scale = peak if peak > 0 else 1.0
        return self._scale

    def wind(self, xy: np.ndarray, step: int) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        uv = np.zeros(xy.shape[:-1] + (2,))
        uv[..., 0] = self.config.wind_speed_mps
        return uv
