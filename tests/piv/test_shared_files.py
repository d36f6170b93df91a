"""The loaders reproduce each shared measured file's grid, spacing, units and valid fraction.

Expected values are derived independently of the loaders: the text formats are parsed with
numpy here, the PIVlab file read with h5py, the DaVis files with lvpyio's raw components, and
the jet's statistics come from shared/data/piv/PROVENANCE.md.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from oslkit_plugins.piv import read_frames, read_series

from _piv_testdata import data_path


# ----------------------------------------------------------------------------- Insight .vec
def _insight_independent(path):
    header = path.read_text().splitlines()[0]
    ni = int(re.search(r"\bI=(\d+)", header).group(1))
    nj = int(re.search(r"\bJ=(\d+)", header).group(1))
    d = np.loadtxt(path, skiprows=1, delimiter=",")
    return ni, nj, d


def test_insight_series_grid_units_and_validity():
    folder = data_path("insight")
    files = sorted(folder.glob("*.vec"))
    series = read_series(folder)
    f = series.frames
    ni, nj, d0 = _insight_independent(files[0])
    assert f.n_frames == len(files) == 5
    assert f.u.shape == (5, nj, ni) == (5, 63, 63)
    # spacing: distinct x values in the file, mm → m
    dx_mm = np.diff(np.unique(d0[:, 0])).mean()
    assert f.spacing[0] == pytest.approx(dx_mm * 1e-3, rel=1e-6)
    assert abs(f.spacing[1]) == pytest.approx(dx_mm * 1e-3, rel=1e-4)
    assert series.length_unit == "m" and f.velocity_unit == "m/s"
    assert f.metadata["file_length_unit"] == "mm" and f.metadata["file_velocity_unit"] == "m/s"
    for t, path in enumerate(files):
        _, _, d = _insight_independent(path)
        assert f.valid[t].mean() == pytest.approx((d[:, 4] > 0).mean())
        # invalid vectors (CHC ≤ 0) are masked with u = v = 0, valid ones keep their value
        assert np.all(f.u[t][~f.valid[t]] == 0) and np.all(f.v[t][~f.valid[t]] == 0)
        good = d[d[:, 4] > 0]
        assert np.sort(f.u[t][f.valid[t]]) == pytest.approx(np.sort(good[:, 2]), abs=1e-6)
    assert series.valid_fraction == pytest.approx(0.9047, abs=1e-3)
    # the file's y runs downward from −0.31 mm; the loader stores it ascending
    assert np.all(np.diff(f.y) > 0) and f.y[-1] == pytest.approx(d0[:, 1].max() * 1e-3)


# ----------------------------------------------------------------------------- OpenPIV .txt
def test_openpiv_text_in_pixels():
    path = data_path("openpiv", "exp1_001_b.txt")
    d = np.loadtxt(path)
    series = read_series(path)
    f = series.frames
    nx, ny = len(np.unique(d[:, 0])), len(np.unique(d[:, 1]))
    assert f.u.shape == (1, ny, nx) == (1, 22, 30)
    assert f.spacing == (16.0, 16.0)
    assert series.length_unit == "px" and f.velocity_unit == "px/frame"
    # the fifth column is a signal-to-noise ratio (not 0/1): every vector is finite and > 0
    expected = (np.isfinite(d[:, 2:4]).all(axis=1) & (d[:, 4] > 0)).mean()
    assert series.valid_fraction == pytest.approx(expected) == pytest.approx(1.0)
    assert "sig2noise" in series.scalars
    row = d[(d[:, 0] == 48) & (d[:, 1] == 16)][0]
    assert f.u[0, 0, 2] == pytest.approx(row[2], abs=1e-6)
    assert f.v[0, 0, 2] == pytest.approx(row[3], abs=1e-6)


def test_openpiv_calibrated_with_pixel_size_and_time_step():
    path = data_path("openpiv", "exp1_001_b.txt")
    raw = read_frames(path)
    cal = read_frames(path, pixel_size_mm=0.05, time_step_s=0.02)
    assert cal.metadata["length_unit"] == "m" and cal.velocity_unit == "m/s"
    assert cal.spacing[0] == pytest.approx(16 * 0.05e-3)
    np.testing.assert_allclose(cal.u, raw.u * 0.05e-3 / 0.02, rtol=1e-5)


# ----------------------------------------------------------------------------- PIVlab .mat
def test_pivlab_session_hdf5():
    h5py = pytest.importorskip("h5py")
    path = data_path("pivlab", "test_pivlab.mat")
    with h5py.File(path, "r") as h:
        # MATLAB arrays appear transposed through h5py: (nx, ny)
        u0 = h["u_0"][()].T
        x0, y0 = h["x_0"][()].T, h["y_0"][()].T
        tv = [h[f"typevector_{k}"][()].T for k in (0, 1)]
        calxy = float(h["calxy"][()].ravel()[0])
    series = read_series(path)
    f = series.frames
    assert calxy == 1.0
    assert f.u.shape == (2,) + u0.shape == (2, 8, 10)
    assert f.spacing == (float(x0[0, 1] - x0[0, 0]), float(y0[1, 0] - y0[0, 0])) == (3.0, 3.0)
    assert series.length_unit == "px" and f.velocity_unit == "px/frame"
    for t in (0, 1):
        assert f.valid[t].mean() == pytest.approx((tv[t] != 0).mean()) == pytest.approx(79 / 80)
    valid = tv[0] != 0
    np.testing.assert_allclose(f.u[0][valid], u0[valid], rtol=1e-6)
    assert not f.valid[0, 0, 0] and f.u[0, 0, 0] == 0  # typevector 0 at the first vector


# ----------------------------------------------------------------------------- DaVis .vc7
def _lvpyio_frame(path):
    lv = pytest.importorskip("lvpyio")
    return lv.read_buffer(str(path))[0]


def test_jet_vc7_matches_provenance():
    folder = data_path("pivmat_jet")
    files = sorted(folder.glob("*.VC7"))
    series = read_series(folder)  # the readme.txt beside the files is skipped
    f = series.frames
    assert f.n_frames == 3 and [str(p) for p in series.files] == [str(p) for p in files]
    assert f.u.shape == (3, 128, 128)
    assert f.spacing[0] == pytest.approx(1.842e-3, rel=1e-3)
    assert f.spacing[1] == pytest.approx(1.842e-3, rel=1e-3)
    assert series.length_unit == "m" and f.velocity_unit == "m/s"
    assert f.metadata["file_length_unit"] == "mm"
    b1 = f.valid[0].mean()
    assert 0.93 <= b1 <= 0.95  # PROVENANCE: about 0.93–0.95 on B00001
    for t, path in enumerate(files):
        raw = _lvpyio_frame(path)
        enabled = np.asarray(raw.enabled[0], bool) & np.asarray(raw.masks[0], bool)
        assert f.valid[t].mean() == pytest.approx(enabled.mean())


def test_jet_first_choice_reproduces_provenance_speeds():
    """PROVENANCE's speed statistics (median ≈ 2.0, p99 ≈ 26 m/s) are those of DaVis's first
    correlation-peak choice (U0/V0), which is what pivpy reads."""
    path = data_path("pivmat_jet", "B00001.VC7")
    f = read_frames(path, davis_choice=0)
    speed = f.speed()[f.valid]
    assert np.median(speed) == pytest.approx(2.0, abs=0.1)
    assert np.percentile(speed, 99) == pytest.approx(26.0, abs=1.5)


def test_jet_active_choice_is_physical():
    """By default the vector DaVis marks active is used (here the post-processed 4th choice):
    its speeds stay within the 12 m/s jet's range, unlike the raw first peak's outliers."""
    path = data_path("pivmat_jet", "B00001.VC7")
    raw = _lvpyio_frame(path)
    ok = np.asarray(raw.enabled[0], bool) & np.asarray(raw.masks[0], bool)
    choice = np.asarray(raw.active_choice[0])
    assert set(np.unique(choice[ok])) == {4}  # DaVis's post-processed pseudo-choice: U3/V3
    slope = raw.scales.i.slope
    expect = np.hypot(raw.components["U3"][0], raw.components["V3"][0])[ok] * slope
    f = read_frames(path)
    speed = f.speed()[f.valid]
    assert np.median(speed) == pytest.approx(np.median(expect), rel=1e-5)
    assert np.percentile(speed, 99) == pytest.approx(np.percentile(expect, 99), rel=1e-5)
    assert np.percentile(speed, 99) < 13.5  # a 12 m/s jet (readme.txt)


def test_jet_direction_in_calibrated_frame():
    """With DaVis's calibrated axes (y up: y = 234.2 − 0.115·row mm) the jet flows along +y:
    its centreline speed decays with y, so the nozzle is below the window, at low y."""
    f = read_frames(data_path("pivmat_jet"))
    # the time-mean of v over the frames that measured each cell
    core = (f.v * f.valid).sum(axis=0) / np.maximum(f.valid.sum(axis=0), 1)
    assert np.mean(f.v[f.valid]) > 0
    centre = core.max(axis=1)
    assert centre[:16].mean() > centre[-16:].mean() + 3  # faster at low y (the nozzle)
    assert f.y[0] == pytest.approx(-0.655e-3, abs=1e-5) and f.y[-1] == pytest.approx(0.2333, abs=1e-3)
