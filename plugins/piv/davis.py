"""LaVision DaVis: binary ``.vc7`` vector buffers (read with LaVision's ``lvpyio``) and the
text export (``#DaVis <version> 2D-vector <grid> <ny> <nx> "x" "mm" "y" "mm" "vel" "m/s"``).

VC7: positions are ``(index + ½) · grid · scale.slope + scale.offset`` (the DaVis scales), the
velocity is the component DaVis marks active per vector (``davis_choice=-1``; DaVis 7 stores up
to four correlation-peak choices and a post-processed one) or a fixed choice 0–3, in the
intensity scale's unit, with the sign of each axis scale applied (lvpyio's convention). A vector
is valid where DaVis has it enabled and unmasked. Text export: rows ``x y Vx Vy [isValid …]``; a
vector is invalid where a validity column is 0 or, without one, where Vx = Vy = 0 exactly
(DaVis writes disabled vectors as zeros).
"""

from __future__ import annotations

import logging
import re
import shlex
from pathlib import Path

import numpy as np

from .errors import PivDataError, PivFileError
from .raw import RawFrame, grid_from_points
from .text import data_block, parse_table, read_text, split_row
from .units import normalise_length_unit, normalise_velocity_unit, parse_duration_s

__all__ = ["read_davis_txt", "read_vc7"]

log = logging.getLogger(__name__)


def _lvpyio():
    try:
        import lvpyio  # LaVision's reader; imported on use so the other formats work without it
    except ImportError:  # pragma: no cover - it is a dependency
        raise PivDataError("reading DaVis .vc7 files needs the lvpyio package: "
                           "pip install lvpyio") from None
    return lvpyio


def read_vc7(path: Path, choice: int = -1) -> list[RawFrame]:
    lv = _lvpyio()
    try:
        buffer = lv.read_buffer(str(path))
    except Exception as exc:  # lvpyio raises RuntimeError with a short reason
        raise PivFileError(path, f"cannot read the DaVis file ({exc}); it is truncated, "
                                 f"corrupt or not a DaVis buffer") from None
    frames = list(buffer)
    if not frames:
        raise PivFileError(path, "the DaVis buffer holds no frames")
    frame = frames[0]
    if not hasattr(frame, "as_masked_array") or not hasattr(frame, "choices"):
        raise PivFileError(path, f"is a DaVis {type(frame).__name__}, not a vector field")
    if len(frames) > 1:
        log.warning("%s holds %d frames (cameras); using the first", path, len(frames))
    try:
        if choice < 0:
            arr = frame.as_masked_array()
            mask = np.ma.getmaskarray(arr["u"])
            u, v = np.asarray(arr["u"].data, float), np.asarray(arr["v"].data, float)
        else:
            if choice >= frame.choices:
                raise PivDataError(f"{path}: davis_choice={choice}, but the file stores "
                                   f"{frame.choices} choice(s) (0…{frame.choices - 1})")
            c, s = frame.components, frame.scales
            slope, offset = s.i.slope, s.i.offset
            u = (np.asarray(c[f"U{choice}"][0], float) * slope + offset) * np.sign(s.x.slope)
            v = (np.asarray(c[f"V{choice}"][0], float) * slope + offset) * np.sign(s.y.slope)
            mask = ~(np.asarray(frame.masks[0], bool) & np.asarray(frame.enabled[0], bool))
        ny, nx = u.shape
        sx, sy, grid = frame.scales.x, frame.scales.y, frame.grid
        x = (np.arange(nx) + 0.5) * grid.x * sx.slope + sx.offset
        y = (np.arange(ny) + 0.5) * grid.y * sy.slope + sy.offset
        scalars = {}
        for name in frame.components:
            if re.fullmatch(r"[UVW]\d|ACTIVE_CHOICE|ENABLED|MASK", name):
                continue
            comp = frame.components[name]
            plane = np.asarray(comp[0], float)
            if plane.shape == (ny, nx):
                scalars[name] = plane * comp.scale.slope + comp.scale.offset
        attrs = {k: (str(val) if not isinstance(val, np.ndarray) else val.tolist())
                 for k, val in frame.attributes.items()}
    except (KeyError, IndexError, AttributeError, ValueError) as exc:
        raise PivFileError(path, f"unexpected DaVis vector layout ({exc})") from None
    dt = parse_duration_s(attrs["FrameDt"]) if "FrameDt" in attrs else None
    raw = RawFrame(path, x, y, u, v, ~mask, normalise_length_unit(sx.unit),
                   normalise_velocity_unit(frame.scales.i.unit), scalars, time_step_s=dt,
                   attrs={"software": "DaVis", "davis_choice": "active" if choice < 0 else choice,
                          "davis": attrs})
    return [raw.ascending()]


_HEADER = re.compile(r"#\s*DaVis\s+(\S+)\s+(\S+)\s+(.*)", re.I)


def read_davis_txt(path: Path) -> list[RawFrame]:
    text = read_text(path)
    lines = text[:65536].splitlines()[:2]
    m = _HEADER.match(lines[0].strip()) if lines else None
    if not m:
        raise PivFileError(path, "expected a '#DaVis <version> 2D-vector …' header", line=1)
    kind = m.group(2)
    try:
        rest = shlex.split(m.group(3))
        grid_px, ny, nx = int(rest[0]), int(rest[1]), int(rest[2])
        labels = rest[3:]
    except (ValueError, IndexError):
        raise PivFileError(path, "the header must give '<grid> <ny> <nx>' after the buffer type",
                           line=1) from None
    if "vector" not in kind.lower():
        raise PivFileError(path, f"is a DaVis {kind!r} export, not a vector field", line=1)
    units = labels[1::2] if len(labels) >= 6 else []
    start, names = 1, None
    if len(lines) > 1 and lines[1].strip() and not re.match(r"\s*[-+.\d]", lines[1]):
        names = [n.lower() for n in split_row(lines[1].replace('"', ""))]
        start = 2
    data = parse_table(path, data_block(text, start), start + 1, min_columns=4)
    if len(data) != nx * ny:
        raise PivFileError(path, f"the header announces {ny} × {nx} = {nx * ny} vectors but the "
                                 f"file holds {len(data)} data rows"
                                 + (" (the file is truncated)" if len(data) < nx * ny else ""),
                           line=start + len(data))
    if names is None or len(names) != data.shape[1]:
        names = ["x", "y", "vx", "vy"] + [f"column{k + 1}" for k in range(4, data.shape[1])]
    cols = {f"c{k}": data[:, k] for k in range(data.shape[1])}
    gx, gy, grid = grid_from_points(path, data[:, 0], data[:, 1], cols)
    if sorted((len(gy), len(gx))) != sorted((ny, nx)):
        raise PivFileError(path, f"the header announces a {ny} × {nx} grid but the vectors form "
                                 f"{len(gy)} × {len(gx)} (distinct y × distinct x)", line=1)
    u, v = grid["c2"], grid["c3"]
    valid_k = next((k for k, n in enumerate(names) if k >= 4 and
                    n.replace("_", "") in ("isvalid", "valid", "enabled")), None)
    if valid_k is None and data.shape[1] > 4 and np.isin(data[:, 4], (0.0, 1.0)).all():
        valid_k = 4
    valid = grid[f"c{valid_k}"] != 0 if valid_k is not None else ~((u == 0) & (v == 0))
    scalars = {names[k]: grid[f"c{k}"] for k in range(4, data.shape[1])}
    return [RawFrame(path, gx, gy, u, v, valid,
                     normalise_length_unit(units[0] if units else ""),
                     normalise_velocity_unit(units[2] if len(units) > 2 else ""), scalars,
                     attrs={"software": f"DaVis {m.group(1)}", "grid_px": grid_px})]
