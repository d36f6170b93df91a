"""The ``piv`` plume source: contract, map units, grid, concentration models, flip, caching,
and the moth policy finding the jet's nozzle."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit import Session, compose
from oslkit.testing import check_plume_source
from oslkit_plugins.piv import read_frames, write_npz

from _piv_testdata import data_path


def _session(cache, *overrides):
    return Session(compose(["output.progress=false", f"cache_dir={cache}", *overrides]))


def _jet(cache, *overrides):
    path = data_path("pivmat_jet")
    return _session(cache, "+experiment=jet_moth", f"plume_source.path={path}", *overrides)


def test_jet_plume_contract_and_map_units(piv_cache):
    with _jet(piv_cache) as s:
        plume = s.build("plume_source")
        check_plume_source(plume)
        a = plume.area
        frames = read_frames(data_path("pivmat_jet"))
        # map units are mm (unit_m = 0.001); the native grid is kept
        assert a.unit_m == 0.001 and plume.cell_size == pytest.approx(1.842, rel=1e-3)
        assert (a.x_min, a.x_max) == pytest.approx((frames.x[0] * 1e3, frames.x[-1] * 1e3))
        assert a.source_x == -20 and a.source_y == 0
        c = plume.concentration_frames
        np.testing.assert_allclose(c, frames.speed() * frames.valid, rtol=1e-6)
        # the uncomputed bottom-left corner has no concentration but a (nearest) wind
        corner = np.array([[a.x_min + 1, a.y_min + 1]])
        assert plume.concentration(corner, 0)[0] == 0
        assert np.hypot(*plume.wind(corner, 0)[0]) > 0


def test_resampled_grid_and_extent(piv_cache):
    with _jet(piv_cache, "plume_source.grid_spacing=5", "plume_source.x_min=-60",
              "plume_source.x_max=20", "plume_source.y_min=0", "plume_source.y_max=200",
              "episode.start.x_range=[-30,-10]", "episode.start.y_range=[150,190]") as s:
        plume = s.build("plume_source")
        x, y, field = plume.concentration_map(0)
        assert x[0] == -60 and x[-1] == 20 and len(x) == 17 and y[-1] == 200 and len(y) == 41
        assert plume.cell_size == 5
        check_plume_source(plume)


def test_flip_mirrors_field_wind_and_source(piv_cache):
    with _jet(piv_cache) as s0:
        p0 = s0.build("plume_source")
        with _jet(piv_cache, "plume_source.flip=true", "episode.start.y_range=[-210,-150]") as s1:
            p1 = s1.build("plume_source")
            a0, a1 = p0.area, p1.area
            assert (a1.y_min, a1.y_max, a1.source_y) == (-a0.y_max, -a0.y_min, -a0.source_y)
            xy = np.array([[-20.0, 100.0], [10.0, 30.0]])
            mirror = xy * [1, -1]
            np.testing.assert_allclose(p1.concentration(mirror, 1), p0.concentration(xy, 1))
            np.testing.assert_allclose(p1.wind(mirror, 2), p0.wind(xy, 2) * [1, -1])
            assert p1.piv_frames().metadata["mirrored"] is True


def test_scalar_concentration_and_metadata_source(tmp_path, piv_cache):
    """An npz with a `c` field and a source position in its metadata."""
    ny, nx = 20, 30
    x, y = np.arange(nx) * 0.01, np.arange(ny) * 0.01  # metres
    gx, gy = np.meshgrid(x, y)
    c = np.exp(-((gx - 0.05) ** 2 + (gy - 0.1) ** 2) / 0.01)
    from oslkit.types import VectorFrames

    frames = VectorFrames(x, y, np.full((2, ny, nx), 0.5, np.float32),
                          np.zeros((2, ny, nx), np.float32), np.ones((2, ny, nx), bool), 1.0,
                          "m/s", {"length_unit": "m"})
    path = tmp_path / "scalar.npz"
    write_npz(path, frames, {"c": np.stack([c, 2 * c])},
              {"source_x": 0.05, "source_y": 0.1, "extent": [0, 0.29, 0, 0.19]})
    with _session(piv_cache, "plume_source=piv", f"plume_source.path={path}",
                  "plume_source.concentration=scalar", "episode.start.x_range=[10,20]",
                  "episode.start.y_range=[5,15]") as s:
        plume = s.build("plume_source")
        a = plume.area
        assert (a.source_x, a.source_y) == pytest.approx((5.0, 10.0))  # cm map units
        assert (a.x_max, a.y_max) == pytest.approx((29.0, 19.0))
        np.testing.assert_allclose(plume.concentration_frames[1], 2 * c, rtol=1e-5)
        check_plume_source(plume)
    with pytest.raises(Exception, match="no such field; its scalar fields: c"):
        compose(["plume_source=piv", f"plume_source.path={path}", f"cache_dir={piv_cache}",
                 "plume_source.concentration=scalar", "plume_source.scalar_field=nope"])


def test_processed_frames_are_cached(tmp_path):
    with _jet(tmp_path) as s:
        first = s.build("plume_source").concentration_frames
    cached = list((tmp_path / "piv").glob("*.npz"))
    assert len(cached) == 1
    with _jet(tmp_path) as s:
        np.testing.assert_array_equal(s.build("plume_source").concentration_frames, first)
    # a different setting is a different entry
    with _jet(tmp_path, "plume_source.resample=nearest", "plume_source.grid_spacing=3") as s:
        s.build("plume_source")
    assert len(list((tmp_path / "piv").glob("*.npz"))) == 2


def test_moth_started_downstream_reaches_the_nozzle(piv_cache):
    """conf/experiment/jet_moth.yaml: surge/cast from downstream starts on the jet (y 150–210 mm)
    to within 20 mm of the nozzle region at (−20, 0) mm."""
    with _jet(piv_cache, "episode.trials=24", "output.records=false") as s:
        results = s.run_trials()
    outcomes = [r.outcome for r in results]
    success = sum(o == "success" for o in outcomes) / len(outcomes)
    assert success >= 0.9, outcomes
    for r in results:
        if r.outcome == "success":
            end = r.trajectory[-1]
            assert np.hypot(end[0] + 20, end[1]) <= 20 + 1e-6
            assert r.trajectory[0][1] >= 150  # it started downstream
