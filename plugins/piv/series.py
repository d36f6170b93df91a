"""A time series of PIV frames from files, a folder or a glob: :func:`read_series`.

Files are taken in natural order (``Run2`` before ``Run10``), each detected from its content,
read, calibrated (see :mod:`.units`) and stacked into one :class:`PivSeries`, whose ``frames``
is an :class:`oslkit.types.VectorFrames`. Every frame must have the first frame's grid.
"""

from __future__ import annotations

import glob as globmod
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from oslkit.types import VectorFrames

from .davis import read_davis_txt, read_vc7
from .detect import PivFormat, detect_format
from .errors import PivDataError, PivFormatError, PivSeriesError
from .insight import read_insight
from .layouts import read_netcdf, read_npz
from .openpiv import read_openpiv
from .pivlab import read_pivlab
from .raw import RawFrame
from .units import Calibration, calibrate

__all__ = ["LoadOptions", "PivSeries", "expand_inputs", "natural_key", "read_file",
           "read_frames", "read_series"]

log = logging.getLogger(__name__)

_READERS: dict[PivFormat, Callable[..., list[RawFrame]]] = {
    PivFormat.insight: read_insight,
    PivFormat.davis_txt: read_davis_txt,
    PivFormat.openpiv: read_openpiv,
    PivFormat.pivlab: read_pivlab,
    PivFormat.npz: read_npz,
    PivFormat.netcdf: read_netcdf,
}


@dataclass(frozen=True)
class LoadOptions:
    """How files are read: the format (``auto`` = detect), units, and DaVis/validity choices."""

    format: PivFormat = PivFormat.auto
    calibration: Calibration = field(default_factory=Calibration)
    #: DaVis .vc7: −1 = the choice DaVis marks active per vector, 0–3 = that correlation peak
    davis_choice: int = -1
    #: drop frames without a single valid vector (with a warning) instead of failing
    skip_invalid_frames: bool = False


@dataclass(frozen=True)
class PivSeries:
    """Frames on one grid, their scalar fields and where they came from.

    Attributes:
        frames: velocities (u, v, valid) with x, y in ``length_unit`` (``m`` once calibrated).
        scalars: other per-vector fields by name, (T, ny, nx) each (0 where invalid).
        length_unit: ``m`` when calibrated, else the file's unit (``px``).
        files: the file of each frame. attrs: file metadata (source position, extent, …) in
            ``length_unit``.
    """

    frames: VectorFrames
    scalars: dict[str, np.ndarray]
    length_unit: str
    files: tuple[Path, ...]
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def valid_fraction(self) -> float:
        return float(self.frames.valid.mean()) if self.frames.valid.size else 0.0

    def mirrored(self) -> "PivSeries":
        """Mirrored across the x-axis like :meth:`VectorFrames.mirrored` (scalars too)."""
        attrs = dict(self.attrs)
        if "source_y" in attrs:
            attrs["source_y"] = -attrs["source_y"]
        if "extent" in attrs:
            x0, x1, y0, y1 = attrs["extent"]
            attrs["extent"] = [x0, x1, -y1, -y0]
        return PivSeries(self.frames.mirrored(),
                         {k: a[:, ::-1, :].copy() for k, a in self.scalars.items()},
                         self.length_unit, self.files, attrs)


def natural_key(path: Path | str) -> list[Any]:
    """Sort key that orders digit runs by value: Run2 < Run10."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", str(path))]


def expand_inputs(inputs: str | Path | Iterable[str | Path]) -> list[Path]:
    """Files named by ``inputs`` (files, folders, globs), each group in natural order.

    A folder gives the files in it whose content is a supported format (others, such as a
    readme, are skipped with a note in the log). Raises PivSeriesError when nothing is found.
    """
    items = [inputs] if isinstance(inputs, (str, Path)) else list(inputs)
    if not items:
        raise PivSeriesError("no PIV input given: name a file, a folder or a glob")
    out: list[Path] = []
    for item in items:
        text = str(item)
        p = Path(text).expanduser()
        if p.is_dir():
            entries = sorted((e for e in p.iterdir() if e.is_file() and not e.name.startswith(".")),
                             key=natural_key)
            if not entries:
                raise PivSeriesError(f"the folder {p} is empty: it holds no PIV files")
            kept, skipped = [], []
            for e in entries:
                try:
                    detect_format(e)
                    kept.append(e)
                except PivFormatError:
                    skipped.append(e.name)
            if skipped:
                log.info("skipping %d file(s) in %s that are no PIV format: %s", len(skipped), p,
                         ", ".join(skipped))
            if not kept:
                raise PivSeriesError(f"the folder {p} holds no PIV files of a supported format "
                                     f"(found only: {', '.join(skipped)})")
            out.extend(kept)
        elif globmod.has_magic(text):
            matches = sorted((Path(m) for m in globmod.glob(str(p), recursive=True)
                              if Path(m).is_file()), key=natural_key)
            if not matches:
                raise PivSeriesError(f"no files match {text!r}")
            out.extend(matches)
        elif p.exists():
            out.append(p)
        else:
            raise PivSeriesError(f"{text}: no such file or folder")
    return out


def read_file(path: Path, options: LoadOptions = LoadOptions()) -> tuple[PivFormat, list[RawFrame]]:
    """(format, frames in file units) of one file."""
    fmt = detect_format(path) if options.format == PivFormat.auto else PivFormat(options.format)
    if fmt == PivFormat.davis_vc7:
        return fmt, read_vc7(path, options.davis_choice)
    return fmt, [f.ascending() for f in _READERS[fmt](path)]


def read_series(inputs: str | Path | Sequence[str | Path],
                options: LoadOptions = LoadOptions()) -> PivSeries:
    """Read, calibrate and stack every frame of ``inputs`` (files, folders or globs)."""
    files = expand_inputs(inputs)
    raws: list[RawFrame] = []
    formats: list[str] = []
    for path in files:
        fmt, frames = read_file(path, options)
        raws.extend(frames)
        formats.extend([fmt.value] * len(frames))
    first = raws[0]
    cal = calibrate(first, options.calibration)
    u, v, valid, kept, kept_formats = [], [], [], [], []
    scalar_names = set(first.scalars)
    for k, (raw, fmt) in enumerate(zip(raws, formats)):
        if raw.shape != first.shape:
            raise PivSeriesError(
                f"{raw.path}: frame of shape {raw.shape[0]} × {raw.shape[1]} (ny × nx) in a series "
                f"whose first frame ({first.path}) is {first.shape[0]} × {first.shape[1]}; "
                f"all frames of a series must share one grid")
        this = calibrate(raw, options.calibration)
        if (this.length_unit, this.velocity_unit) != (cal.length_unit, cal.velocity_unit) or \
                not np.allclose(raw.x * this.length_factor, first.x * cal.length_factor) or \
                not np.allclose(raw.y * this.length_factor, first.y * cal.length_factor):
            raise PivSeriesError(f"{raw.path}: its grid or units ({this.how}) differ from those "
                                 f"of the first frame ({first.path}: {cal.how})")
        if not raw.valid.any():
            where = f"{raw.path}" + (f" (frame {raw.attrs['frame']})" if "frame" in raw.attrs else "")
            if options.skip_invalid_frames:
                log.warning("skipping %s: it holds no valid vector", where)
                continue
            raise PivDataError(f"{where}: every vector of this frame is invalid (masked, flagged "
                               f"or NaN); remove the file or set skip_invalid_frames=true")
        u.append(raw.u * this.velocity_factor)
        v.append(raw.v * this.velocity_factor)
        valid.append(raw.valid)
        kept.append(raw)
        kept_formats.append(fmt)
        scalar_names &= set(raw.scalars)
    if not kept:
        raise PivDataError(f"no frame of {len(raws)} in {_describe(files)} holds a valid vector")
    valid_arr = np.stack(valid)
    scalars = {name: np.where(valid_arr, np.stack([r.scalars[name] for r in kept]), 0.0)
               .astype(np.float32) for name in sorted(scalar_names)}
    frame_dt = first.frame_dt_s or 1.0
    attrs: dict[str, Any] = {}
    for key in ("source_x", "source_y"):
        if key in first.attrs:
            attrs[key] = float(first.attrs[key]) * cal.length_factor
    if "extent" in first.attrs:
        attrs["extent"] = [float(e) * cal.length_factor for e in first.attrs["extent"]]
    pixel_m = options.calibration.pixel_size_mm * 1e-3 or first.pixel_size_m
    dt = options.calibration.time_step_s or first.time_step_s
    if pixel_m:
        attrs["pixel_size_m"] = pixel_m
    if dt:
        attrs["time_step_s"] = dt
    u_arr, v_arr = np.stack(u).astype(np.float32), np.stack(v).astype(np.float32)
    meta = {
        "source": "measured PIV", "format": sorted(set(kept_formats))[0] if len(set(kept_formats)) == 1
        else sorted(set(kept_formats)), "files": [str(r.path) for r in kept],
        "software": first.attrs.get("software", ""), "length_unit": cal.length_unit,
        "file_length_unit": first.length_unit or "unstated",
        "file_velocity_unit": first.velocity_unit or "unstated", "units": cal.how,
        "valid_fraction": float(valid_arr.mean()),
    }
    if "davis_choice" in first.attrs:
        meta["davis_choice"] = first.attrs["davis_choice"]
    frames = VectorFrames(first.x * cal.length_factor, first.y * cal.length_factor, u_arr, v_arr,
                          valid_arr, frame_dt, cal.velocity_unit or "unstated", meta)
    log.info("read %d PIV frame(s) of %d × %d (ny × nx) from %s [%s]: %s; %.1f%% valid",
             frames.n_frames, len(frames.y), len(frames.x), _describe(files), meta["format"],
             cal.how, 100 * meta["valid_fraction"])
    return PivSeries(frames, scalars, cal.length_unit, tuple(r.path for r in kept), attrs)


def read_frames(inputs: str | Path | Sequence[str | Path], **options: Any) -> VectorFrames:
    """The VectorFrames of :func:`read_series` (keyword options as in :class:`LoadOptions`,
    plus the :class:`~.units.Calibration` fields)."""
    cal_keys = {"pixel_size_mm", "length_scale", "time_step_s", "velocity_scale"}
    cal = Calibration(**{k: options.pop(k) for k in list(options) if k in cal_keys})
    if "format" in options:
        options["format"] = PivFormat(options["format"])
    return read_series(inputs, LoadOptions(calibration=cal, **options)).frames


def _describe(files: Sequence[Path]) -> str:
    if len(files) == 1:
        return str(files[0])
    parents = {f.parent for f in files}
    return f"{len(files)} files in {parents.pop()}" if len(parents) == 1 else f"{len(files)} files"
