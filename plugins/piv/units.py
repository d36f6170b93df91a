"""Unit calibration: lengths to metres and velocities to m/s, or as far as the data allows.

Lengths: a file in m, cm, mm or µm converts directly; a file in pixels needs the pixel size
(``pixel_size_mm``, or the file's own, e.g. Insight's ``MicrometersPerPixelX``). Velocities: a
file in m/s, cm/s or mm/s converts directly; a displacement in px per image pair needs the pixel
size and the pair's time step (``time_step_s``, or the file's own, e.g. DaVis ``FrameDt``).
``length_scale`` and ``velocity_scale`` override the file's units (for files that state none, or
the wrong one). Whatever cannot be calibrated stays in px or px/frame and is reported.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass

from .raw import RawFrame

__all__ = ["Calibration", "Calibrated", "calibrate", "normalise_length_unit",
           "normalise_velocity_unit", "parse_duration_s"]

log = logging.getLogger(__name__)

_LENGTH_M = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6}
_VELOCITY_MPS = {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3, "um/s": 1e-6}


def normalise_length_unit(text: str | None) -> str:
    """A file's length unit as one of m, cm, mm, um, px, or "" when unknown."""
    t = (text or "").strip().strip("[]()").strip().lower().replace("µ", "u").replace("μ", "u")
    if t in ("m", "meter", "meters", "metre", "metres"):
        return "m"
    if t in ("cm", "mm", "um"):
        return t
    if t in ("micron", "microns", "micrometer", "micrometers"):
        return "um"
    if t in ("px", "pix", "pixel", "pixels"):
        return "px"
    return ""


def normalise_velocity_unit(text: str | None) -> str:
    """A file's velocity unit as one of m/s, cm/s, mm/s, um/s, px/frame, px/s or ""."""
    t = (text or "").strip().strip("[]()").strip().lower().replace("µ", "u").replace("μ", "u")
    t = t.replace(" ", "").replace("sec", "s")
    if t in _VELOCITY_MPS:
        return t
    if t in ("px", "pix", "pixel", "pixels", "px/frame", "pix/frame", "pixel/frame",
             "pixels/frame", "px/pair", "displacement"):
        return "px/frame"
    if t in ("px/s", "pix/s", "pixel/s", "pixels/s"):
        return "px/s"
    return ""


def parse_duration_s(text: str) -> float | None:
    """'40 us' → 4e-05; '2000.0' with a default of µs is the caller's business."""
    m = re.match(r"\s*([-+0-9.eE]+)\s*([a-zµμ]*)", str(text))
    if not m:
        return None
    value = float(m.group(1))
    unit = m.group(2).replace("µ", "u").replace("μ", "u") or "s"
    scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}.get(unit)
    return value * scale if scale is not None else None


@dataclass(frozen=True)
class Calibration:
    """User-supplied unit settings (0 = take it from the file)."""

    pixel_size_mm: float = 0.0
    length_scale: float = 0.0    # metres per file length unit (overrides the file)
    time_step_s: float = 0.0     # time between the two images of a pair
    velocity_scale: float = 0.0  # m/s per file velocity unit (overrides the file)

    def __post_init__(self) -> None:
        for name in ("pixel_size_mm", "length_scale", "time_step_s", "velocity_scale"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be ≥ 0 (0 = from the file); got {getattr(self, name)}")


@dataclass(frozen=True)
class Calibrated:
    """Factors that turn a frame's file units into the reported units."""

    length_factor: float
    length_unit: str       # "m" or "px" (or "" when the file's unit is unknown and kept)
    velocity_factor: float
    velocity_unit: str     # "m/s" or "px/frame"/"px/s"/"" when kept
    how: str               # a sentence for the log and the metadata


def calibrate(frame: RawFrame, cal: Calibration) -> Calibrated:
    """How to convert ``frame`` (its file units plus ``cal``) to metres and m/s."""
    pixel_m = cal.pixel_size_mm * 1e-3 if cal.pixel_size_mm > 0 else frame.pixel_size_m
    dt = cal.time_step_s if cal.time_step_s > 0 else frame.time_step_s
    notes = []
    if cal.length_scale > 0:
        lf, lu = cal.length_scale, "m"
        notes.append(f"lengths × {cal.length_scale:g} m (length_scale)")
    elif frame.length_unit in _LENGTH_M:
        lf, lu = _LENGTH_M[frame.length_unit], "m"
        notes.append(f"lengths {frame.length_unit}" + (" → m" if frame.length_unit != "m" else ""))
    elif frame.length_unit == "px" and pixel_m:
        lf, lu = pixel_m, "m"
        notes.append(f"lengths px × {pixel_m * 1e3:g} mm/px → m")
    else:
        lf, lu = 1.0, frame.length_unit or ""
        notes.append(f"lengths kept in {frame.length_unit or 'unstated units'}"
                     + (" (set pixel_size_mm to calibrate)" if frame.length_unit in ("px", "") else ""))
    vu_file = frame.velocity_unit
    if cal.velocity_scale > 0:
        vf, vu = cal.velocity_scale, "m/s"
        notes.append(f"velocities × {cal.velocity_scale:g} m/s (velocity_scale)")
    elif vu_file in _VELOCITY_MPS:
        vf, vu = _VELOCITY_MPS[vu_file], "m/s"
        notes.append(f"velocities {vu_file}" + (" → m/s" if vu_file != "m/s" else ""))
    elif vu_file == "px/frame" and pixel_m and dt:
        vf, vu = pixel_m / dt, "m/s"
        notes.append(f"velocities px/frame × {pixel_m * 1e3:g} mm/px ÷ {dt:g} s → m/s")
    elif vu_file == "px/s" and pixel_m:
        vf, vu = pixel_m, "m/s"
        notes.append(f"velocities px/s × {pixel_m * 1e3:g} mm/px → m/s")
    else:
        vf, vu = 1.0, vu_file
        missing = [n for n, ok in (("pixel_size_mm", pixel_m), ("time_step_s", dt)) if not ok]
        notes.append(f"velocities kept in {vu_file or 'unstated units'}"
                     + (f" (set {' and '.join(missing)} to calibrate)" if missing else ""))
    return Calibrated(lf, lu, vf, vu, "; ".join(notes))
