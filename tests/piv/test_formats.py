"""Format detection, series assembly, units, masking and the other formats, on small files
written here (and on the shared files where a round trip needs real data)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from oslkit_plugins.piv import (PivFormat, detect_format, read_frames, read_series, write_netcdf,
                                write_npz)
from oslkit_plugins.piv.resample import resample_frames

from _piv_testdata import data_path, write_openpiv


def _field(ny=4, nx=5, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(1.0, 0.3, (ny, nx)), rng.normal(0.0, 0.3, (ny, nx))


# ----------------------------------------------------------------------------- detection
def test_detection_is_by_content_not_suffix(tmp_path):
    vec = next(iter(sorted(data_path("insight").glob("*.vec"))))
    vc7 = data_path("pivmat_jet", "B00001.VC7")
    mat = data_path("pivlab", "test_pivlab.mat")
    cases = {vec: PivFormat.insight, vc7: PivFormat.davis_vc7, mat: PivFormat.pivlab}
    for src, fmt in cases.items():
        disguised = tmp_path / f"{src.stem}.dat"
        shutil.copyfile(src, disguised)
        assert detect_format(disguised) == fmt
    u, v = _field()
    txt = write_openpiv(tmp_path / "a.vec", u, v)  # OpenPIV .vec holds the same columns
    assert detect_format(txt) == PivFormat.openpiv
    f = read_frames(txt)
    np.testing.assert_allclose(f.u[0], u, rtol=1e-5)
    # and the loaders give the same frames whatever the name
    a = read_frames(tmp_path / f"{vec.stem}.dat")
    b = read_frames(vec)
    np.testing.assert_array_equal(a.u, b.u)


def test_natural_order_of_a_glob_and_a_folder(tmp_path):
    for k in (10, 2, 1):
        u = np.full((3, 4), float(k))
        write_openpiv(tmp_path / f"Run{k}.txt", u, np.zeros_like(u))
    (tmp_path / "notes.md").write_text("not PIV\n")
    for inputs in (tmp_path / "Run*.txt", tmp_path):
        series = read_series(inputs)
        assert [p.name for p in series.files] == ["Run1.txt", "Run2.txt", "Run10.txt"]
        assert series.frames.u[:, 0, 0].tolist() == [1.0, 2.0, 10.0]


def test_invalid_vectors_are_masked(tmp_path):
    u, v = _field()
    u[1, 2] = np.nan                       # NaN
    mask = np.zeros_like(u)
    mask[0, 0] = 1                         # OpenPIV mask column: 1 = invalid
    f = read_frames(write_openpiv(tmp_path / "m.txt", u, v, mask))
    assert not f.valid[0, 1, 2] and not f.valid[0, 0, 0]
    assert f.valid.sum() == u.size - 2
    assert f.u[0, 1, 2] == 0 and f.u[0, 0, 0] == 0 and f.v[0, 0, 0] == 0


def test_insight_pixel_export_calibrated_from_its_header(tmp_path):
    """An Insight export in pixels carries MicrometersPerPixel and MicrosecondsPerDeltaT."""
    nx, ny = 4, 3
    header = ('TITLE="t" VARIABLES="X pixel", "Y pixel", "U pixel", "V pixel", "CHC", '
              'DATASETAUXDATA MicrometersPerPixelX="20.0" DATASETAUXDATA '
              f'MicrosecondsPerDeltaT="500.0" ZONE I={nx}, J={ny}, F=POINT')
    rows = [f"{16 * (i + 1)}, {16 * (j + 1)}, 2.0, -1.0, {1 if (i, j) != (0, 0) else 0}"
            for j in range(ny) for i in range(nx)]
    path = tmp_path / "px.vec"
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    series = read_series(path)
    f = series.frames
    assert series.length_unit == "m" and f.velocity_unit == "m/s"
    assert f.spacing[0] == pytest.approx(16 * 20e-6)
    # 2 px per pair × 20 µm/px ÷ 500 µs = 0.08 m/s
    assert f.u[0][f.valid[0]] == pytest.approx(0.08)
    assert f.metadata["file_length_unit"] == "px" and "MicrometersPerPixel" not in f.metadata["units"]
    assert "mm/px" in f.metadata["units"]
    assert not f.valid[0, 0, 0]


def test_davis_text_export_round_trip(tmp_path):
    vc7 = data_path("pivmat_jet", "B00001.VC7")
    ref = read_frames(vc7)
    ny, nx = ref.u.shape[1:]
    gx, gy = np.meshgrid(ref.x * 1e3, ref.y * 1e3)
    valid = ref.valid[0]
    for with_validity in (True, False):
        path = tmp_path / f"export_{with_validity}.txt"
        cols = [gx.ravel(), gy.ravel(), ref.u[0].ravel(), ref.v[0].ravel()]
        names = "x y Vx Vy"
        if with_validity:
            cols.append(valid.ravel().astype(float))
            names += " isValid"
        header = (f'#DaVis 8.4.0 2D-vector 16 {ny} {nx} "position" "mm" "position" "mm" '
                  f'"velocity" "m/s"\n')
        with open(path, "w") as fh:
            fh.write(header)
            if with_validity:
                fh.write(names + "\n")
            np.savetxt(fh, np.stack(cols, axis=1), fmt="%.7g", delimiter="\t")
        assert detect_format(path) == PivFormat.davis_txt
        f = read_frames(path)
        assert f.u.shape == ref.u.shape and f.velocity_unit == "m/s"
        np.testing.assert_allclose(f.x, ref.x, rtol=1e-5, atol=1e-9)
        np.testing.assert_array_equal(f.valid, ref.valid)  # isValid, or zero vectors
        np.testing.assert_allclose(f.u, ref.u, rtol=1e-5, atol=1e-6)


def test_npz_and_netcdf_layouts_round_trip(tmp_path):
    series = read_series(data_path("pivmat_jet"))
    npz, nc = tmp_path / "jet.npz", tmp_path / "jet.nc"
    write_npz(npz, series.frames, series.scalars, {"source_x": -0.02, "source_y": 0.0})
    write_netcdf(nc, series.frames, series.scalars, {"source_x": -0.02, "source_y": 0.0})
    assert detect_format(npz) == PivFormat.npz and detect_format(nc) == PivFormat.netcdf
    for path in (npz, nc):
        back = read_series(path)
        f = back.frames
        assert back.length_unit == "m" and f.velocity_unit == "m/s"
        np.testing.assert_array_equal(f.valid, series.frames.valid)
        np.testing.assert_allclose(f.u, series.frames.u)
        np.testing.assert_allclose(f.x, series.frames.x)
        assert back.attrs["source_x"] == pytest.approx(-0.02)
        assert set(back.scalars) == set(series.scalars)


def test_netcdf4_hdf5_layout_read_with_h5py(tmp_path):
    h5py = pytest.importorskip("h5py")
    u, v = _field(3, 4)
    path = tmp_path / "field.nc"
    with h5py.File(path, "w") as h:
        h["x"] = np.arange(4) * 2.0
        h["y"] = np.arange(3) * 2.0
        h["x"].attrs["units"] = "mm"
        h["u"] = u[None].astype(np.float32)
        h["v"] = v[None].astype(np.float32)
        h["u"].attrs["units"] = "m/s"
        h["c"] = np.abs(u)[None]
    assert detect_format(path) == PivFormat.netcdf
    series = read_series(path)
    assert series.length_unit == "m" and series.frames.spacing[0] == pytest.approx(2e-3)
    np.testing.assert_allclose(series.scalars["c"][0], np.abs(u), rtol=1e-6)


def test_pivlab_v5_export(tmp_path):
    sio = pytest.importorskip("scipy.io")
    u, v = _field(3, 4)
    x, y = np.meshgrid(np.arange(4) * 8.0 + 8, np.arange(3) * 8.0 + 8)
    tv = np.ones_like(u)
    tv[2, 3] = 0

    def cell(a):  # a 1×1 MATLAB cell array holding one frame
        c = np.empty((1, 1), dtype=object)
        c[0, 0] = a
        return c

    path = tmp_path / "export.mat"
    sio.savemat(path, {"x": cell(x), "y": cell(y), "u_original": cell(u), "v_original": cell(v),
                       "typevector_original": cell(tv), "calxy": 0.001, "caluv": 0.05})
    assert detect_format(path) == PivFormat.pivlab
    series = read_series(path)
    f = series.frames
    assert f.u.shape == (1, 3, 4) and series.length_unit == "m" and f.velocity_unit == "m/s"
    assert not f.valid[0, 2, 3] and f.valid.sum() == 11
    # PIVlab's calibration: x · calxy (m/px), u · caluv (m/s per px/frame)
    assert f.spacing == pytest.approx((8 * 0.001, 8 * 0.001))
    np.testing.assert_allclose(f.u[0][f.valid[0]], 0.05 * u[tv != 0], rtol=1e-6)


# ----------------------------------------------------------------------------- resampling
def test_bilinear_is_exact_on_a_linear_field_and_validity_is_conservative(tmp_path):
    ny, nx = 6, 7
    gx, gy = np.meshgrid(np.arange(nx) * 16.0 + 16, np.arange(ny) * 16.0 + 16)
    u = 0.1 * gx + 0.05 * gy
    mask = np.zeros_like(u)
    mask[3, 3] = 1
    frames = read_frames(write_openpiv(tmp_path / "lin.txt", u, np.zeros_like(u), mask))
    x = np.arange(16.0, 16 * nx + 1, 4.0)
    y = np.arange(16.0, 16 * ny + 1, 4.0)
    lin, _ = resample_frames(frames, {}, x, y, "bilinear")
    X, Y = np.meshgrid(x, y)
    ok = lin.valid[0]
    np.testing.assert_allclose(lin.u[0][ok], (0.1 * X + 0.05 * Y)[ok], rtol=1e-5)
    # every target cell that draws on the masked vector (x = y = 64 px) is invalid
    near = (np.abs(X - 64) < 16) & (np.abs(Y - 64) < 16)
    assert not ok[near].any() and ok[~near].all()
    near_nn, _ = resample_frames(frames, {}, x, y, "nearest")
    # nearest: exactly the targets nearer to the masked vector than to any other (ties aside)
    nn_bad = (np.abs(X - 64) < 8) & (np.abs(Y - 64) < 8)
    nn_good = (np.abs(X - 64) > 8) | (np.abs(Y - 64) > 8)
    assert not near_nn.valid[0][nn_bad].any() and near_nn.valid[0][nn_good].all()
    # outside the measured area (beyond half a cell) is invalid
    out, _ = resample_frames(frames, {}, np.array([-40.0, 16.0]), np.array([16.0]), "bilinear")
    assert out.valid[0].tolist() == [[False, True]]
