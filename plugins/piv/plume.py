"""``piv``: a plume source that replays measured PIV frames (cycling: step k reads frame k mod T).

The frames are read (any supported format, a file, folder or glob), calibrated to metres and
m/s, converted to map units (``unit_m`` metres each), resampled onto the simulation grid and
turned into a concentration: |V| of the valid vectors (paper Eq. 2) or a scalar field of the
files. The wind is the measured velocity; where no vector was measured it is the nearest
measured one (``wind_fill=nearest``), so an anemometer reads a wind everywhere. The frames are
read when the component is built, so bad files and settings are reported at startup, and the
result is cached under the run's ``cache_dir``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import tempfile
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Optional

import numpy as np

from oslkit.grid import FramePlume
from oslkit.locks import build_lock
from oslkit.types import SearchArea, VectorFrames

from .detect import PivFormat
from .errors import PivConfigError, PivDataError, PivSeriesError
from .resample import Resample, regular_axis, resample_frames
from .series import LoadOptions, PivSeries, expand_inputs, read_series
from .units import Calibration

__all__ = ["ConcentrationModel", "PivConfig", "PivPlumeSource", "WindFill"]

log = logging.getLogger(__name__)

#: bump when the processing changes, so stale cached frames are not reused
CACHE_VERSION = 1


class ConcentrationModel(str, Enum):
    speed = "speed"    # c = |V| of the valid vectors (paper Eq. 2)
    scalar = "scalar"  # c = the scalar field ``scalar_field`` of the files


class WindFill(str, Enum):
    nearest = "nearest"  # cells without a vector take the nearest measured one
    zero = "zero"        # cells without a vector have no wind


@dataclass
class PivConfig:
    """Settings of the measured-PIV plume source. Positions and spacings are in map units
    (``unit_m`` metres each); ``None`` takes the value from the files' metadata or the measured
    area."""

    #: a PIV file, a folder of them, or a glob (``runs/*.vec``); frames in natural order
    path: str = ""
    #: what the files are and where to get them, said when ``path`` is unset or not found (an
    #: experiment made for particular measurements names them here)
    data_help: str = ""
    #: the format, or ``auto`` to detect it from each file's content
    format: PivFormat = PivFormat.auto
    #: mm per pixel, for files in pixels (0 = from the file, e.g. Insight's MicrometersPerPixel)
    pixel_size_mm: float = 0.0
    #: metres per file length unit, overriding the file's unit (0 = the file's unit)
    length_scale: float = 0.0
    #: time between the two images of a pair, for px/frame velocities (0 = from the file)
    time_step_s: float = 0.0
    #: m/s per file velocity unit, overriding the file's unit (0 = the file's unit)
    velocity_scale: float = 0.0
    #: DaVis .vc7: −1 = the vector choice DaVis marks active, 0–3 = that correlation peak
    davis_choice: int = -1
    #: drop frames without any valid vector (with a warning) instead of failing
    skip_invalid_frames: bool = False
    #: metres per map unit (the paper: 0.01, 1 unit = 1 cm)
    unit_m: float = 0.01
    #: the map (and grid) extent; None = the file's metadata, else the measured area
    x_min: Optional[float] = None
    x_max: Optional[float] = None
    y_min: Optional[float] = None
    y_max: Optional[float] = None
    #: the source position; None = the file's metadata (required if the files hold none)
    source_x: Optional[float] = None
    source_y: Optional[float] = None
    #: simulation grid spacing; 0 = the measured spacing (no resampling on the measured area)
    grid_spacing: float = 0.0
    resample: Resample = Resample.bilinear
    concentration: ConcentrationModel = ConcentrationModel.speed
    #: the scalar field used when concentration=scalar (npz/netCDF ``c``, a column name, …)
    scalar_field: str = "c"
    wind_fill: WindFill = WindFill.nearest
    #: mirror the source and the field across the x-axis (the paper's flipped map)
    flip: bool = False
    #: time between frames (s); 0 = from the files (else 1 s)
    frame_dt_s: float = 0.0
    #: cache the processed frames under the run's cache_dir
    cache: bool = True
    #: the setup in words for the LLM's prompt ("… find the source of an odor plume in
    #: <environment>"); empty: "an air flow measured by particle image velocimetry"
    environment: str = ""

    def __post_init__(self) -> None:
        for name in ("pixel_size_mm", "length_scale", "time_step_s", "velocity_scale",
                     "grid_spacing", "frame_dt_s"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be ≥ 0 (0 = from the files); got {value}")
        if not (np.isfinite(self.unit_m) and self.unit_m > 0):
            raise ValueError(f"unit_m must be > 0 (metres per map unit); got {self.unit_m}")
        if self.davis_choice < -1 or self.davis_choice > 3:
            raise ValueError(f"davis_choice must be -1 (active) or 0…3; got {self.davis_choice}")
        for lo, hi in (("x_min", "x_max"), ("y_min", "y_max")):
            a, b = getattr(self, lo), getattr(self, hi)
            if (a is None) != (b is None):
                raise ValueError(f"give both {lo} and {hi}, or neither (None = from the data); "
                                 f"got {lo}={a}, {hi}={b}")
            if a is not None and not a < b:
                raise ValueError(f"{lo} must be < {hi}; got {a} and {b}")
        if (self.source_x is None) != (self.source_y is None):
            raise ValueError(f"give both source_x and source_y, or neither; got "
                             f"source_x={self.source_x}, source_y={self.source_y}")
        if self.concentration == ConcentrationModel.scalar and not self.scalar_field:
            raise ValueError("concentration=scalar needs scalar_field (the field's name)")

    def load_options(self) -> LoadOptions:
        return LoadOptions(format=PivFormat(self.format),
                           calibration=Calibration(self.pixel_size_mm, self.length_scale,
                                                   self.time_step_s, self.velocity_scale),
                           davis_choice=self.davis_choice,
                           skip_invalid_frames=self.skip_invalid_frames)


@dataclass(frozen=True)
class _Processed:
    """The unflipped result of loading: map-unit grid, concentration, wind, area."""

    conc: np.ndarray
    piv: VectorFrames
    wind: VectorFrames
    extent: tuple[float, float, float, float]
    source: tuple[float, float]


class PivPlumeSource(FramePlume):
    """Measured PIV frames replayed as a plume: concentration |V| (or a scalar field) and the
    measured wind, on the configured map; ``flip=true`` mirrors it across the x-axis."""

    environment_description = "an air flow measured by particle image velocimetry"

    Config = PivConfig

    def __init__(self, config: PivConfig, context: Any) -> None:
        super().__init__(config, context)
        if not config.path:
            raise PivConfigError("plume_source.path is not set: " + (
                config.data_help or "give a PIV file, a folder of them or a glob (e.g. "
                                    "plume_source.path=data/run*.vec)"))
        # Read now, so a bad file or a source outside the field is reported at startup.
        try:
            self._ensure()
        except PivSeriesError as exc:
            if not config.data_help:
                raise
            raise PivSeriesError(f"plume_source.path={config.path}: {exc}; "
                                 f"{config.data_help}") from None

    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """Settings that build this source without user data (for oslkit.testing's contract
        checks): a small synthetic jet, 3 frames in the npz layout, written into ``workdir``."""
        from .layouts import write_npz

        path = Path(workdir) / "example_jet.npz"
        if not path.exists():
            rng = np.random.default_rng(0)
            x, y = np.arange(40) * 0.005, np.arange(30) * 0.005 - 0.075  # metres
            gx, gy = np.meshgrid(x, y)
            width = 0.01 + 0.1 * gx
            u = 0.2 + 4.0 * np.exp(-(gy / width) ** 2) * np.sqrt(0.05 / (gx + 0.05))
            u = u[None] + rng.normal(0, 0.05, (3,) + u.shape)
            valid = np.ones(u.shape, bool)
            valid[:, :3, -5:] = False  # a corner without vectors
            frames = VectorFrames(x, y, u.astype(np.float32), np.zeros_like(u, np.float32),
                                  valid, 1.0, "m/s", {"length_unit": "m"})
            write_npz(path, frames, attrs={"source_x": 0.0, "source_y": 0.0})
        return {"path": str(path)}

    @property
    def area(self) -> SearchArea:
        p = self._processed()
        x0, x1, y0, y1 = p.extent
        a = SearchArea(x0, x1, y0, y1, p.source[0], p.source[1], self.config.unit_m)
        return a.mirrored() if self.config.flip else a

    def piv_frames(self) -> VectorFrames:
        """The measured frames on the simulation grid (after ``flip``), invalid cells kept."""
        p = self._processed()
        return p.piv.mirrored() if self.config.flip else p.piv

    def _load(self) -> tuple[np.ndarray, VectorFrames]:
        p = self._processed()
        if self.config.flip:
            return p.conc[:, ::-1, :].copy(), p.wind.mirrored()
        return p.conc, p.wind

    # ------------------------------------------------------------------ processing
    def _processed(self) -> _Processed:
        if getattr(self, "_proc", None) is None:
            self._proc = self._load_cached()
        return self._proc

    def _cache_path(self) -> Path | None:
        c = self.config
        if not c.cache or self.context is None or self.context.cache_dir is None:
            return None
        files = expand_inputs(c.path)
        stamp = []
        for f in files:
            st = f.stat()
            stamp.append([str(f.resolve()), st.st_size, st.st_mtime_ns])
        params = {k: (v.value if isinstance(v, Enum) else v)
                  for k, v in dataclasses.asdict(c).items() if k not in ("flip", "cache", "path", "environment")}
        blob = json.dumps({"v": CACHE_VERSION, "files": stamp, **params}, sort_keys=True,
                          default=str).encode()
        return Path(self.context.cache_dir) / "piv" / f"{hashlib.sha256(blob).hexdigest()[:16]}.npz"

    def _load_cached(self) -> _Processed:
        path = self._cache_path()
        if path is None:
            return self._process(read_series(self.config.path, self.config.load_options()))
        proc = self._read_cache(path)
        if proc is not None:
            return proc
        # concurrent runs on one cache folder process the files once (oslkit.locks)
        with build_lock(path, f"processing the PIV files {self.config.path}"):
            proc = self._read_cache(path)
            if proc is not None:
                return proc
            proc = self._process(read_series(self.config.path, self.config.load_options()))
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
            try:
                with os.fdopen(fd, "wb") as fh:
                    np.savez(fh, x=proc.piv.x, y=proc.piv.y, u=proc.piv.u, v=proc.piv.v,
                             valid=proc.piv.valid, wind_u=proc.wind.u, wind_v=proc.wind.v,
                             wind_valid=proc.wind.valid, conc=proc.conc,
                             extent=np.asarray(proc.extent), source=np.asarray(proc.source),
                             frame_dt_s=np.asarray(proc.piv.frame_dt_s),
                             metadata=np.asarray(json.dumps(dict(proc.piv.metadata), default=str)))
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        return proc

    def _read_cache(self, path: Path) -> _Processed | None:
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["metadata"]))
                x, y = z["x"], z["y"]
                dt = float(z["frame_dt_s"])
                piv = VectorFrames(x, y, z["u"], z["v"], z["valid"], dt, "m/s", meta)
                wind = VectorFrames(x, y, z["wind_u"], z["wind_v"], z["wind_valid"], dt,
                                    "m/s", meta)
                proc = _Processed(z["conc"], piv, wind, tuple(z["extent"].tolist()),
                                  tuple(z["source"].tolist()))
            log.debug("PIV frames from cache %s", path)
            return proc
        except Exception as exc:  # a damaged cache entry is rebuilt, not fatal
            log.warning("ignoring unreadable cached PIV frames %s (%s)", path, exc)
            return None

    def _process(self, series: PivSeries) -> _Processed:
        c = self.config
        fr = series.frames
        if series.length_unit != "m" or fr.velocity_unit != "m/s":
            raise PivDataError(
                f"{c.path}: the PIV data is in {series.length_unit or 'unstated'} and "
                f"{fr.velocity_unit} ({fr.metadata.get('units', '')}); the plume needs metres "
                f"and m/s: set plume_source.pixel_size_mm and plume_source.time_step_s (or "
                f"length_scale / velocity_scale)")
        scale = 1.0 / c.unit_m
        x, y = fr.x * scale, fr.y * scale
        dt = c.frame_dt_s or fr.frame_dt_s
        measured = VectorFrames(x, y, fr.u, fr.v, fr.valid, dt, "m/s", dict(fr.metadata))
        dx, dy = measured.spacing
        m_ext = (float(x[0]), float(x[-1]), float(y[0]), float(y[-1]))
        attrs = series.attrs
        if c.x_min is not None:
            ext_x = (c.x_min, c.x_max)
        elif "extent" in attrs:
            ext_x = (attrs["extent"][0] * scale, attrs["extent"][1] * scale)
        else:
            ext_x = m_ext[:2]
        if c.y_min is not None:
            ext_y = (c.y_min, c.y_max)
        elif "extent" in attrs:
            ext_y = (attrs["extent"][2] * scale, attrs["extent"][3] * scale)
        else:
            ext_y = m_ext[2:]
        extent = (float(ext_x[0]), float(ext_x[1]), float(ext_y[0]), float(ext_y[1]))
        if c.source_x is not None:
            source = (float(c.source_x), float(c.source_y))
        elif "source_x" in attrs and "source_y" in attrs:
            source = (attrs["source_x"] * scale, attrs["source_y"] * scale)
        else:
            raise PivConfigError(
                f"plume_source: {c.path} holds no source position: set plume_source.source_x "
                f"and source_y (map units, 1 = {c.unit_m:g} m); the measured area spans "
                f"x {m_ext[0]:.4g}…{m_ext[1]:.4g}, y {m_ext[2]:.4g}…{m_ext[3]:.4g}")
        half = (abs(dx) / 2, abs(dy) / 2)
        if not (m_ext[0] - half[0] <= source[0] <= m_ext[1] + half[0] and
                m_ext[2] - half[1] <= source[1] <= m_ext[3] + half[1]):
            raise PivConfigError(
                f"plume_source: the source ({source[0]:.4g}, {source[1]:.4g}) lies outside the "
                f"measured area of {c.path} (x {m_ext[0] - half[0]:.4g}…{m_ext[1] + half[0]:.4g}, "
                f"y {m_ext[2] - half[1]:.4g}…{m_ext[3] + half[1]:.4g} map units, "
                f"1 = {c.unit_m:g} m): set source_x/source_y inside it")
        if not (extent[0] <= source[0] <= extent[1] and extent[2] <= source[1] <= extent[3]):
            raise PivConfigError(
                f"plume_source: the source {source} lies outside the map x {extent[0]:g}…"
                f"{extent[1]:g}, y {extent[2]:g}…{extent[3]:g}")
        sx = c.grid_spacing or abs(dx)
        sy = c.grid_spacing or abs(dy)
        gx, gy = regular_axis(extent[0], extent[1], sx), regular_axis(extent[2], extent[3], sy)
        piv, scalars = resample_frames(measured, series.scalars, gx, gy, c.resample)
        if not piv.valid.any(axis=(1, 2)).all():
            bad = int(np.flatnonzero(~piv.valid.any(axis=(1, 2)))[0])
            raise PivConfigError(f"plume_source: frame {bad + 1} of {c.path} has no valid vector "
                                 f"inside the map x {extent[0]:g}…{extent[1]:g}, y {extent[2]:g}…"
                                 f"{extent[3]:g}: widen the map or move it onto the data")
        conc = self._concentration(piv, scalars, series)
        wind = _fill_wind(piv) if c.wind_fill == WindFill.nearest else piv
        log.info("piv plume: %d frame(s) on a %d × %d grid (spacing %.4g × %.4g map units), "
                 "map x %.4g…%.4g, y %.4g…%.4g, source (%.4g, %.4g), 1 unit = %g m, "
                 "concentration %s", piv.n_frames, len(gy), len(gx), sx, sy, *extent, *source,
                 c.unit_m, c.concentration.value)
        return _Processed(conc, piv, wind, extent, source)

    def _concentration(self, piv: VectorFrames, scalars: dict[str, np.ndarray],
                       series: PivSeries) -> np.ndarray:
        c = self.config
        if c.concentration == ConcentrationModel.speed:
            return (piv.speed() * piv.valid).astype(np.float32)
        if c.scalar_field not in scalars:
            raise PivConfigError(
                f"plume_source.scalar_field={c.scalar_field!r}: {c.path} holds no such field; "
                f"its scalar fields: {', '.join(sorted(scalars)) or '(none)'}")
        field = np.nan_to_num(scalars[c.scalar_field], nan=0.0) * piv.valid
        if (field < 0).any():
            log.warning("scalar field %r has negative values; clipping them to 0", c.scalar_field)
        return np.maximum(field, 0.0).astype(np.float32)


def _fill_wind(piv: VectorFrames) -> VectorFrames:
    """The frames with every invalid cell given its nearest valid cell's vector."""
    from scipy.ndimage import distance_transform_edt

    u, v = piv.u.copy(), piv.v.copy()
    for t in range(piv.n_frames):
        if piv.valid[t].all():
            continue
        iy, ix = distance_transform_edt(~piv.valid[t], return_distances=False,
                                        return_indices=True)
        u[t], v[t] = piv.u[t][iy, ix], piv.v[t][iy, ix]
    return VectorFrames(piv.x, piv.y, u, v, np.ones_like(piv.valid), piv.frame_dt_s,
                        piv.velocity_unit, {**piv.metadata, "wind_fill": "nearest"})
