"""Helpers of the PIV tests: the measured files in ../shared/data/piv (never copied
into the repository) and small synthetic files written into tmp_path."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest

#: the shared data folder beside the checkout: <repo>/../shared/data/piv
DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "piv"


def data_path(*parts: str) -> Path:
    """A file or folder under the shared PIV data; skips the test when it is absent."""
    p = DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared PIV data not found at {p} (CI puts ../shared/data beside the "
                    f"checkout; see shared/data/piv/PROVENANCE.md)")
    return p


def write_openpiv(path: Path, u: np.ndarray, v: np.ndarray, extra: np.ndarray | None = None,
                  spacing: float = 16.0, decimal: str = ".", delimiter: str = "\t") -> Path:
    """An OpenPIV text file (x y u v [extra]) with x fastest, in pixels (``decimal=","``:
    written with decimal commas, as a spreadsheet on a German locale does)."""
    ny, nx = u.shape
    gx, gy = np.meshgrid((np.arange(nx) + 1) * spacing, (np.arange(ny) + 1) * spacing)
    cols = [gx.ravel(), gy.ravel(), u.ravel(), v.ravel()]
    if extra is not None:
        cols.append(extra.ravel())
    buf = io.StringIO()
    np.savetxt(buf, np.stack(cols, axis=1), fmt="%.6g", delimiter=delimiter)
    body = buf.getvalue()
    path.write_text(to_decimal_comma(body) if decimal == "," else body)
    return path


def to_decimal_comma(text: str) -> str:
    """``text`` as a German-locale exporter writes it: decimal commas, and the three-digit
    exponents of the Windows C runtime (``3.17294e-05`` → ``3,17294e-005``)."""
    return re.sub(r"e([-+])(\d\d)\b", r"e\g<1>0\2", text.replace(".", ","))


def write_davis_txt(path: Path, x_mm: np.ndarray, y_mm: np.ndarray, u: np.ndarray,
                    v: np.ndarray, columns: dict[str, np.ndarray] | None = None,
                    decimal: str = ".", grid_px: int = 32) -> Path:
    """A DaVis text export (``#DaVis`` header; rows ``x y Vx Vy [columns…]``, tab-separated, x
    fastest) of a (ny, nx) field; ``columns`` (name → (ny, nx), e.g. ``isValid``) adds a names
    line. ``decimal=","`` writes it as DaVis does on a German locale."""
    ny, nx = u.shape
    gx, gy = np.meshgrid(x_mm, y_mm)
    columns = columns or {}
    cols = [gx.ravel(), gy.ravel(), u.ravel(), v.ravel()]
    cols += [np.asarray(c, float).ravel() for c in columns.values()]
    buf = io.StringIO()
    np.savetxt(buf, np.stack(cols, axis=1), fmt="%.6g", delimiter="\t")
    body = buf.getvalue()
    header = (f'#DaVis 8.1.6 2D-vector {grid_px} {ny} {nx} "position" "mm" "position" "mm" '
              f'"velocity" "m/s"\n')
    if columns:
        header += "\t".join(["x", "y", "Vx", "Vy", *columns]) + "\n"
    path.write_text(header + (to_decimal_comma(body) if decimal == "," else body))
    return path
