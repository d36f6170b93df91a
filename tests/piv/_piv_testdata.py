"""Helpers of the PIV tests: the measured files in ../shared/data/piv (never copied
into the repository) and small synthetic files written into tmp_path."""

from __future__ import annotations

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
                  spacing: float = 16.0) -> Path:
    """An OpenPIV text file (x y u v [extra]) with x fastest, in pixels."""
    ny, nx = u.shape
    gx, gy = np.meshgrid((np.arange(nx) + 1) * spacing, (np.arange(ny) + 1) * spacing)
    cols = [gx.ravel(), gy.ravel(), u.ravel(), v.ravel()]
    if extra is not None:
        cols.append(extra.ravel())
    np.savetxt(path, np.stack(cols, axis=1), fmt="%.6g", delimiter="\t")
    return path
