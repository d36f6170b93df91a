"""Resampling a series onto another regular grid (the simulation grid).

``nearest`` copies the nearest measured vector; ``bilinear`` interpolates between the four
surrounding ones. Validity is resampled conservatively: a target cell is valid only if every
measured vector it draws on (with a non-zero weight) is valid, and cells outside the measured
area (beyond half a cell from its edge vectors) are invalid.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from oslkit.types import VectorFrames

__all__ = ["Resample", "regular_axis", "resample_frames"]


class Resample(str, Enum):
    nearest = "nearest"
    bilinear = "bilinear"


def regular_axis(lo: float, hi: float, step: float) -> np.ndarray:
    """Cell centres lo, lo + step, … up to hi (inclusive within rounding)."""
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return lo + step * np.arange(max(n, 1))


def _nearest(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index into src, inside mask) for each dst coordinate."""
    d = src[1] - src[0] if len(src) > 1 else 1.0
    f = (dst - src[0]) / d
    i = np.rint(f).astype(np.intp)
    inside = (f >= -0.5 - 1e-9) & (f <= len(src) - 0.5 + 1e-9)
    return np.clip(i, 0, len(src) - 1), inside


def _linear(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(i0, i1, weight of i1, inside) for each dst coordinate; outside the centres' span
    (but within half a cell) the edge vector is used alone."""
    if len(src) == 1:
        i = np.zeros(len(dst), np.intp)
        return i, i, np.zeros(len(dst)), np.ones(len(dst), bool)
    d = src[1] - src[0]
    f = (dst - src[0]) / d
    inside = (f >= -0.5 - 1e-9) & (f <= len(src) - 0.5 + 1e-9)
    fc = np.clip(f, 0.0, len(src) - 1.0)
    i0 = np.clip(np.floor(fc).astype(np.intp), 0, len(src) - 2)
    w = fc - i0
    return i0, i0 + 1, w, inside


def resample_frames(frames: VectorFrames, scalars: dict[str, np.ndarray], x: np.ndarray,
                    y: np.ndarray, method: Resample | str = Resample.bilinear
                    ) -> tuple[VectorFrames, dict[str, np.ndarray]]:
    """``frames`` and its scalar fields on the grid (x, y); see the module docstring."""
    method = Resample(method)
    same = (len(x) == len(frames.x) and len(y) == len(frames.y) and
            np.allclose(x, frames.x) and np.allclose(y, frames.y))
    if same:
        return frames, scalars
    fields = {"u": frames.u, "v": frames.v, **scalars}
    if method == Resample.nearest:
        ix, inx = _nearest(frames.x, x)
        iy, iny = _nearest(frames.y, y)
        valid = frames.valid[:, iy][:, :, ix] & (iny[:, None] & inx[None, :])
        out = {k: a[:, iy][:, :, ix] for k, a in fields.items()}
    else:
        x0, x1, wx, inx = _linear(frames.x, x)
        y0, y1, wy, iny = _linear(frames.y, y)
        wx, wy = wx[None, None, :], wy[None, :, None]

        def gather(a: np.ndarray, iy_: np.ndarray, ix_: np.ndarray) -> np.ndarray:
            return a[:, iy_][:, :, ix_]

        corners = ((y0, x0, (1 - wy) * (1 - wx)), (y0, x1, (1 - wy) * wx),
                   (y1, x0, wy * (1 - wx)), (y1, x1, wy * wx))
        valid = np.broadcast_to((iny[:, None] & inx[None, :])[None],
                                (frames.n_frames, len(y), len(x))).copy()
        for iy_, ix_, w in corners:
            # a corner that contributes must be valid (conservative validity)
            valid &= gather(frames.valid, iy_, ix_) | (w == 0)
        out = {}
        for k, a in fields.items():
            acc = np.zeros((frames.n_frames, len(y), len(x)), np.float64)
            for iy_, ix_, w in corners:
                acc += w * gather(a, iy_, ix_)
            out[k] = acc
    out = {k: np.where(valid, a, 0.0).astype(np.float32) for k, a in out.items()}
    meta = {**frames.metadata, "resampled": {"method": method.value, "from_shape":
                                             [len(frames.y), len(frames.x)],
                                             "to_shape": [len(y), len(x)]}}
    res = VectorFrames(np.asarray(x, float), np.asarray(y, float), out.pop("u"), out.pop("v"),
                       valid, frames.frame_dt_s, frames.velocity_unit, meta)
    return res, out
