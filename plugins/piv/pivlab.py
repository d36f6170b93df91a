"""PIVlab ``.mat``: a saved session (``resultslist``) or a MAT-file export (``x``, ``y``,
``u_original``/``u_filtered``, ``typevector_*``, ``calxy``, ``caluv``).

MATLAB v5/v7 files are read with :func:`scipy.io.loadmat`, v7.3 (HDF5) ones with h5py. The
session's ``resultslist`` rows are x, y, u, v, typevector (rows 1–5) and the filtered u, v,
typevector (rows 7–9, when validation was run); the filtered result is used where present.
``typevector`` 0 marks a masked vector (invalid), 1 a measured one, 2 an interpolated one
(kept); NaN vectors are invalid. ``calxy`` / ``caluv`` of 1 mean uncalibrated px and px/frame;
otherwise PIVlab's calibrated units, m and m/s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from oslkit.extras import require

from .errors import PivFileError
from .raw import RawFrame, check_regular

__all__ = ["read_pivlab"]

_EXPORT_SETS = (("u_filtered", "v_filtered", "typevector_filtered"),
                ("u_original", "v_original", "typevector_original"))


def read_pivlab(path: Path) -> list[RawFrame]:
    head = path.read_bytes()[:128]
    if head.startswith(b"MATLAB 5.0 MAT-file") or (head[:4] != b"\x89HDF" and b"MATLAB 7.3" not in head):
        frames, calxy, caluv = _read_v5(path)
    else:
        frames, calxy, caluv = _read_hdf5(path)
    if not frames:
        raise PivFileError(path, "the PIVlab file holds no analysed frames", field="resultslist")
    calibrated = not (calxy == 1.0 and caluv == 1.0)
    out = []
    for k, (x, y, u, v, tv) in enumerate(frames):
        out.append(_frame(path, k, x, y, u, v, tv, calibrated, calxy, caluv))
    return out


def _frame(path: Path, k: int, x: np.ndarray, y: np.ndarray, u: np.ndarray, v: np.ndarray,
           tv: np.ndarray | None, calibrated: bool, calxy: float, caluv: float) -> RawFrame:
    field = f"frame {k + 1}"
    arrays = [np.asarray(a, float) for a in (x, y, u, v)] + ([np.asarray(tv, float)] if tv is not None else [])
    if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 2:
        raise PivFileError(path, f"x, y, u, v and typevector differ in shape "
                                 f"({', '.join(str(a.shape) for a in arrays)})", field=field)
    x, y, u, v = arrays[:4]
    # MATLAB arrays are (rows = y, columns = x); h5py sees them transposed. Orient by x.
    if x.shape[0] > 1 and np.ptp(x[:, 0]) > 0 and np.ptp(x[0, :]) == 0:
        arrays = [a.T for a in arrays]
        x, y, u, v = arrays[:4]
    tv_arr = arrays[4] if tv is not None else np.ones(u.shape)
    gx, gy = x[0, :], y[:, 0]
    if not (np.allclose(x, gx[None, :]) and np.allclose(y, gy[:, None])):
        raise PivFileError(path, "x and y do not form a rectangular grid", field=field)
    check_regular(path, gx, "x")
    check_regular(path, gy, "y")
    if calibrated:
        # PIVlab keeps pixels in its results and multiplies by calxy (m/px) and caluv
        # (m/s per px/frame) on export; do the same
        gx, gy, u, v = gx * calxy, gy * calxy, u * caluv, v * caluv
    frame = RawFrame(path, gx, gy, u, v, tv_arr != 0,
                     "m" if calibrated else "px", "m/s" if calibrated else "px/frame",
                     {"typevector": tv_arr},
                     attrs={"software": "PIVlab", "calxy": calxy, "caluv": caluv, "frame": k + 1})
    return frame.ascending()


# ----------------------------------------------------------------------------- MATLAB v5/v7
def _read_v5(path: Path) -> tuple[list, float, float]:
    import scipy.io

    try:
        mat = scipy.io.loadmat(str(path), squeeze_me=False, struct_as_record=True)
    except Exception as exc:
        raise PivFileError(path, f"cannot read the MAT-file ({exc}); it is truncated or "
                                 f"corrupt") from None
    calxy, caluv = _scalar(mat.get("calxy"), 1.0), _scalar(mat.get("caluv"), 1.0)
    if "resultslist" in mat:
        rl = mat["resultslist"]
        frames = []
        for k in range(rl.shape[1]):
            frames.append(_pick_session([_cell(rl[r, k]) if r < rl.shape[0] else None
                                         for r in range(rl.shape[0])]))
        return [f for f in frames if f is not None], calxy, caluv
    for keys in _EXPORT_SETS:
        if keys[0] in mat and "x" in mat and "y" in mat:
            cells = [mat[n] if n in mat else None for n in ("x", "y") + keys]
            n = cells[2].size if cells[2].dtype == object else 1
            frames = []
            for k in range(n):
                parts = [(_cell(c.flat[k]) if c.dtype == object else c) if c is not None else None
                         for c in cells]
                if parts[2] is not None and parts[2].size:
                    frames.append(tuple(parts))
            return frames, calxy, caluv
    raise PivFileError(path, "no PIVlab results in the MAT-file (neither 'resultslist' nor "
                             "'u_original'/'u_filtered' with 'x', 'y')", field="resultslist")


def _cell(value: Any) -> np.ndarray | None:
    a = np.asarray(value)
    while a.dtype == object and a.size == 1:
        a = np.asarray(a.flat[0])
    return a if a.size else None


def _pick_session(rows: list[np.ndarray | None]) -> tuple | None:
    """(x, y, u, v, typevector) of one resultslist column, filtered when available."""
    def get(r: int) -> np.ndarray | None:
        return rows[r] if r < len(rows) else None

    x, y = get(0), get(1)
    if x is None or y is None or get(2) is None:
        return None
    uf, vf = get(6), get(7)
    if uf is not None and vf is not None and uf.shape == x.shape:
        return x, y, uf, vf, get(8) if get(8) is not None else get(4)
    return x, y, get(2), get(3), get(4)


def _scalar(value: Any, default: float) -> float:
    try:
        return float(np.asarray(value).ravel()[0])
    except (TypeError, ValueError, IndexError):
        return default


# ----------------------------------------------------------------------------- HDF5 (v7.3)
def _read_hdf5(path: Path) -> tuple[list, float, float]:
    h5py = require("h5py", by="reading a PIVlab v7.3 MAT-file")

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise PivFileError(path, f"cannot open the HDF5 MAT-file ({exc}); it is truncated or "
                                 f"corrupt") from None
    try:
        with f:
            calxy = _scalar(f["calxy"][()], 1.0) if "calxy" in f else 1.0
            caluv = _scalar(f["caluv"][()], 1.0) if "caluv" in f else 1.0
            if "resultslist" in f:
                rl = f["resultslist"]
                refs = rl[()]
                # MATLAB's (rows, frames) cell is stored transposed: (frames, rows)
                frames = []
                for k in range(refs.shape[0]):
                    rows = [_deref(f, refs[k, r]) for r in range(refs.shape[1])]
                    frames.append(_pick_session(rows))
                return [fr for fr in frames if fr is not None], calxy, caluv
            for keys in _EXPORT_SETS:
                if keys[0] in f and "x" in f and "y" in f:
                    items = [f[n] if n in f else None for n in ("x", "y") + keys]
                    n = items[2].size if items[2].dtype == object else 1
                    frames = []
                    for k in range(n):
                        parts = [None if d is None else
                                 (_deref(f, d[()].flat[k]) if d.dtype == object else d[()])
                                 for d in items]
                        if parts[2] is not None:
                            frames.append(tuple(parts))
                    return frames, calxy, caluv
    except (KeyError, OSError, ValueError, TypeError) as exc:
        raise PivFileError(path, f"unreadable PIVlab HDF5 content ({exc})") from None
    raise PivFileError(path, "no PIVlab results in the HDF5 MAT-file (neither 'resultslist' "
                             "nor 'u_original'/'u_filtered' with 'x', 'y')", field="resultslist")


def _deref(f: Any, ref: Any) -> np.ndarray | None:
    try:
        a = np.asarray(f[ref][()])
    except (ValueError, KeyError, TypeError):
        return None
    # MATLAB writes empty cells as a 2-element uint64 "dimensions" array
    if a.ndim < 2 or a.size <= 2:
        return None
    return a.astype(float)
