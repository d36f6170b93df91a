"""oslkit's own PIV layouts: NumPy ``.npz`` and netCDF (documented in ``docs/piv.md``).

Both hold a whole series on one grid: ``x`` (nx,), ``y`` (ny,) ascending cell centres; ``u``,
``v`` (T, ny, nx) or (ny, nx); optional ``valid`` (same shape; default: finite u and v) and any
other (T, ny, nx) array as a scalar field (``c`` for a concentration). Units and metadata are
attributes: ``length_unit``, ``velocity_unit``, ``frame_dt_s``, ``time_step_s``,
``pixel_size_m``, ``source_x``, ``source_y`` (in ``length_unit``), ``extent`` (x_min, x_max,
y_min, y_max in ``length_unit``) and ``metadata`` (a JSON string). netCDF files are written as
netCDF-3 (scipy.io.netcdf_file, readable by every netCDF tool); netCDF-4 (HDF5) files in the
same layout are read with h5py.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from oslkit.extras import require

from .errors import PivFileError
from .raw import RawFrame, check_regular
from .units import normalise_length_unit, normalise_velocity_unit

__all__ = ["LAYOUT_VERSION", "read_netcdf", "read_npz", "write_netcdf", "write_npz"]

LAYOUT_VERSION = 1
_RESERVED = {"x", "y", "u", "v", "valid", "time", "length_unit", "velocity_unit", "frame_dt_s",
             "time_step_s", "pixel_size_m", "source_x", "source_y", "extent", "metadata",
             "oslkit_piv_layout"}
_ATTR_KEYS = ("length_unit", "velocity_unit", "frame_dt_s", "time_step_s", "pixel_size_m",
              "source_x", "source_y", "extent", "metadata", "Conventions")


# ----------------------------------------------------------------------------- reading
def _frames_from_arrays(path: Path, arrays: Mapping[str, np.ndarray],
                        attrs: Mapping[str, Any]) -> list[RawFrame]:
    for name in ("x", "y", "u", "v"):
        if name not in arrays:
            raise PivFileError(path, f"the layout needs arrays x, y, u, v; {name!r} is missing "
                                     f"(found: {', '.join(sorted(arrays)) or 'none'})", field=name)
    x = np.asarray(arrays["x"], float).ravel()
    y = np.asarray(arrays["y"], float).ravel()
    u = np.asarray(arrays["u"], float)
    v = np.asarray(arrays["v"], float)
    if u.ndim == 2:
        u, v = u[None], v[None]
    shape = (len(y), len(x))
    for name, a in (("u", u), ("v", v)):
        if a.ndim != 3 or a.shape[1:] != shape:
            raise PivFileError(path, f"{name} must have shape (T, ny, nx) = (T, {shape[0]}, "
                                     f"{shape[1]}) to match y and x; got {a.shape}", field=name)
    if "valid" in arrays:
        valid = np.asarray(arrays["valid"])
        valid = valid[None] if valid.ndim == 2 else valid
        if valid.shape != u.shape:
            raise PivFileError(path, f"valid must have the shape of u {u.shape}; got "
                                     f"{valid.shape}", field="valid")
        valid = valid.astype(bool)
    else:
        valid = np.ones(u.shape, bool)
    scalars = {}
    for name, a in arrays.items():
        if name in _RESERVED:
            continue
        a = np.asarray(a)
        a = a[None] if a.ndim == 2 else a
        if a.shape == u.shape and a.dtype.kind in "fiub":
            scalars[name] = a.astype(float)
    for name, c in (("x", x), ("y", y)):
        if len(c) > 1 and not (np.all(np.diff(c) > 0) or np.all(np.diff(c) < 0)):
            raise PivFileError(path, f"{name} must be monotonic", field=name)
        check_regular(path, np.sort(c), name)

    def num(key: str) -> float | None:
        value = attrs.get(key)
        try:
            value = float(np.asarray(value).ravel()[0]) if value is not None else None
        except (TypeError, ValueError, IndexError):
            raise PivFileError(path, f"attribute {key} must be a number; got {value!r}",
                               field=key) from None
        return value if value is not None and np.isfinite(value) and value > 0 else None

    meta: dict[str, Any] = {"software": "oslkit layout"}
    for key in ("source_x", "source_y"):
        if attrs.get(key) is not None:
            meta[key] = float(np.asarray(attrs[key]).ravel()[0])
    if attrs.get("extent") is not None:
        ext = np.asarray(attrs["extent"], float).ravel()
        if len(ext) != 4:
            raise PivFileError(path, f"extent must be (x_min, x_max, y_min, y_max); got "
                                     f"{ext.tolist()}", field="extent")
        meta["extent"] = ext.tolist()
    if attrs.get("metadata"):
        try:
            meta["file_metadata"] = json.loads(str(attrs["metadata"]))
        except json.JSONDecodeError:
            meta["file_metadata"] = str(attrs["metadata"])
    lu = _text(attrs.get("length_unit"))
    vu = _text(attrs.get("velocity_unit"))
    frames = []
    for t in range(u.shape[0]):
        frames.append(RawFrame(
            path, x, y, u[t], v[t], valid[t], normalise_length_unit(lu) or lu,
            normalise_velocity_unit(vu) or vu, {k: a[t] for k, a in scalars.items()},
            pixel_size_m=num("pixel_size_m"), time_step_s=num("time_step_s"),
            frame_dt_s=num("frame_dt_s"), attrs={**meta, "frame": t + 1}).ascending())
    return frames


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    a = np.asarray(value)
    if a.dtype.kind == "S":
        return a.tobytes().decode("utf-8", "replace").strip("\x00")
    return str(a.item() if a.ndim == 0 else a.ravel()[0])


def read_npz(path: Path) -> list[RawFrame]:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile.BadZipFile, ValueError, EOFError, …
        raise PivFileError(path, f"cannot read the .npz archive ({exc}); it is truncated or "
                                 f"corrupt") from None
    attrs = {k: arrays[k] for k in list(arrays) if arrays[k].ndim == 0 or k == "extent"}
    return _frames_from_arrays(path, arrays, attrs)


def read_netcdf(path: Path) -> list[RawFrame]:
    head = path.read_bytes()[:8]
    if head.startswith(b"CDF"):
        return _read_netcdf3(path)
    return _read_netcdf4(path)


def _read_netcdf3(path: Path) -> list[RawFrame]:
    from scipy.io import netcdf_file

    try:
        with netcdf_file(str(path), "r", mmap=False, maskandscale=False) as nc:
            arrays, units = {}, {}
            for name, var in nc.variables.items():
                a = np.array(var.data)
                fill = getattr(var, "_FillValue", None)
                if fill is not None and a.dtype.kind == "f":
                    a = np.where(a == fill, np.nan, a)
                arrays[name] = a
                units[name] = _text(getattr(var, "units", ""))
            # global attributes are attributes of the file object (scipy's public API)
            attrs = {k: (v.decode() if isinstance(v, bytes) else v)
                     for k in _ATTR_KEYS if (v := getattr(nc, k, None)) is not None}
    except Exception as exc:
        raise PivFileError(path, f"cannot read the netCDF file ({exc}); it is truncated or "
                                 f"corrupt") from None
    for unit_key, var in (("length_unit", "x"), ("velocity_unit", "u")):
        if unit_key not in attrs and units.get(var):
            attrs[unit_key] = units[var]
    return _frames_from_arrays(path, arrays, attrs)


def _read_netcdf4(path: Path) -> list[RawFrame]:
    h5py = require("h5py", by="reading a netCDF-4 PIV file")

    try:
        with h5py.File(path, "r") as f:
            arrays, attrs = {}, {k: _text(v) if isinstance(v, (bytes, str)) else v
                                 for k, v in f.attrs.items()}
            for name, ds in f.items():
                if isinstance(ds, h5py.Dataset) and ds.dtype.kind in "fiub":
                    a = ds[()]
                    fill = ds.attrs.get("_FillValue")
                    if fill is not None and a.dtype.kind == "f":
                        a = np.where(a == np.asarray(fill).ravel()[0], np.nan, a)
                    arrays[name] = a
            for unit_key, var in (("length_unit", "x"), ("velocity_unit", "u")):
                if unit_key not in attrs and var in f and "units" in f[var].attrs:
                    attrs[unit_key] = _text(f[var].attrs["units"])
    except OSError as exc:
        raise PivFileError(path, f"cannot read the netCDF-4/HDF5 file ({exc}); it is truncated "
                                 f"or corrupt") from None
    return _frames_from_arrays(path, arrays, attrs)


# ----------------------------------------------------------------------------- writing
def _atomic(path: Path, write) -> None:
    """Write through a temporary file and rename, so a crash never leaves half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=path.suffix + ".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _layout_attrs(frames, attrs: Mapping[str, Any]) -> dict[str, Any]:
    meta = {k: v for k, v in frames.metadata.items() if _jsonable(v)}
    out = {"length_unit": str(frames.metadata.get("length_unit", "")),
           "velocity_unit": frames.velocity_unit, "frame_dt_s": float(frames.frame_dt_s),
           "metadata": json.dumps(meta, default=str)}
    for key in ("time_step_s", "pixel_size_m", "source_x", "source_y"):
        if attrs.get(key) is not None:
            out[key] = float(attrs[key])
    if attrs.get("extent") is not None:
        out["extent"] = np.asarray(attrs["extent"], float)
    return out


def _jsonable(value: Any) -> bool:
    try:
        json.dumps(value)
        return True
    except (TypeError, ValueError):
        return False


def write_npz(path: Path, frames, scalars: Mapping[str, np.ndarray] | None = None,
              attrs: Mapping[str, Any] | None = None, compress: bool = False) -> None:
    """Write a series (:class:`oslkit.types.VectorFrames` plus scalar fields) as the npz layout."""
    scalars, attrs = dict(scalars or {}), dict(attrs or {})
    clash = sorted(set(scalars) & _RESERVED)
    if clash:
        raise ValueError(f"scalar fields may not be named {clash} (reserved layout names)")
    payload: dict[str, Any] = {"x": frames.x, "y": frames.y, "u": frames.u.astype(np.float32),
                               "v": frames.v.astype(np.float32), "valid": frames.valid,
                               "oslkit_piv_layout": np.int64(LAYOUT_VERSION)}
    payload.update({k: np.asarray(a, np.float32) for k, a in scalars.items()})
    for key, value in _layout_attrs(frames, attrs).items():
        payload[key] = np.asarray(value)
    saver = np.savez_compressed if compress else np.savez

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            saver(fh, **payload)

    _atomic(Path(path), write)


def write_netcdf(path: Path, frames, scalars: Mapping[str, np.ndarray] | None = None,
                 attrs: Mapping[str, Any] | None = None) -> None:
    """Write a series as the netCDF layout (netCDF-3 classic, 64-bit offsets)."""
    from scipy.io import netcdf_file

    scalars, attrs = dict(scalars or {}), dict(attrs or {})
    meta = _layout_attrs(frames, attrs)
    length_unit = meta.pop("length_unit")
    velocity_unit = meta.pop("velocity_unit")

    def write(tmp: str) -> None:
        with netcdf_file(tmp, "w", version=2) as nc:
            nc.createDimension("time", frames.n_frames)
            nc.createDimension("y", len(frames.y))
            nc.createDimension("x", len(frames.x))
            t = nc.createVariable("time", "f8", ("time",))
            t[:] = np.arange(frames.n_frames) * frames.frame_dt_s
            t.units = "s"
            for name, coord in (("x", frames.x), ("y", frames.y)):
                var = nc.createVariable(name, "f8", (name,))
                var[:] = coord
                var.units = length_unit
            for name, data in (("u", frames.u), ("v", frames.v)):
                var = nc.createVariable(name, "f4", ("time", "y", "x"))
                var[:] = data.astype(np.float32)
                var.units = velocity_unit
            valid = nc.createVariable("valid", "i1", ("time", "y", "x"))
            valid[:] = frames.valid.astype(np.int8)
            valid.long_name = "1 where a vector was measured, 0 where not"
            for name, data in scalars.items():
                var = nc.createVariable(name, "f4", ("time", "y", "x"))
                var[:] = np.asarray(data, np.float32)
            nc.Conventions = f"oslkit-piv-{LAYOUT_VERSION}"
            nc.length_unit = length_unit
            nc.velocity_unit = velocity_unit
            for key, value in meta.items():
                setattr(nc, key, value)

    _atomic(Path(path), write)
