"""The flipped map is the original mirrored across the x-axis, and so is what a robot does on it."""

from __future__ import annotations

import numpy as np
import pytest

STARTS = [(150.0, 30.0), (120.0, -40.0), (180.0, 0.0), (100.0, 70.0), (60.0, -20.0),
          (190.0, -75.0), (130.0, 13.0), (170.0, 55.0)]


def test_flipped_frames_mirror_the_original(make_session):
    original = make_session("plume_source.flip=false").pipeline.plume_source
    flipped = make_session("plume_source.flip=true").pipeline.plume_source
    assert np.array_equal(flipped.concentration_frames, original.concentration_frames[:, ::-1, :])
    w, wf = original.wind_frames, flipped.wind_frames
    assert np.array_equal(wf.y, -w.y[::-1])
    assert np.array_equal(wf.u, w.u[:, ::-1, :])
    assert np.array_equal(wf.v, -w.v[:, ::-1, :])
    assert np.abs(w.v).max() > 0  # the meander makes v non-zero, so the sign test means something
    a, af = original.area, flipped.area
    assert (af.source_x, af.source_y) == (a.source_x, -a.source_y)
    assert (af.y_min, af.y_max) == (-a.y_max, -a.y_min)
    piv, pivf = original.piv_frames(), flipped.piv_frames()
    assert np.array_equal(pivf.valid, piv.valid[:, ::-1, :])
    assert np.array_equal(pivf.v, -piv.v[:, ::-1, :])


def test_flipped_point_lookups_mirror(make_session):
    original = make_session("plume_source.flip=false").pipeline.plume_source
    flipped = make_session("plume_source.flip=true").pipeline.plume_source
    rng = np.random.default_rng(1)
    xy = np.stack([rng.uniform(0, 200, 200), rng.uniform(-110, 110, 200)], axis=1)
    mirror = xy * [1, -1]
    for step in (0, 5, 133):
        assert np.array_equal(flipped.concentration(mirror, step), original.concentration(xy, step))
        assert np.array_equal(flipped.wind(mirror, step), original.wind(xy, step) * [1, -1])


@pytest.mark.parametrize("mode", ["fixed", "alternate"])
def test_mirrored_runs_give_mirrored_trajectories(make_session, fixed_start, mode):
    common = [f"policy.mode={mode}", "episode.time_limit_s=250"]
    if mode == "alternate":
        common.append("policy.sweep_steps=10")
    original = make_session(*common, "plume_source.flip=false", "policy.cast_side=1",
                            *fixed_start(STARTS)).run_trials()
    flipped = make_session(*common, "plume_source.flip=true", "policy.cast_side=-1",
                           *fixed_start([(x, -y) for x, y in STARTS])).run_trials()
    assert len(original) == len(flipped) == len(STARTS)
    for a, b in zip(original, flipped):
        assert a.trial == b.trial
        assert b.outcome == a.outcome and b.steps == a.steps, f"trial {a.trial}"
        # Equal up to rounding: the surge heading is π − α on one map and α + π on the other,
        # equal angles whose cosines differ in the last bit (~1e-14 units after 250 steps).
        assert np.allclose(b.trajectory, a.trajectory * [1, -1], rtol=0, atol=1e-9), \
            f"trial {a.trial}"
        # ... while every reading is exactly the same: the robots visit the mirrored cells
        assert np.array_equal(b.columns["concentration"], a.columns["concentration"],
                              equal_nan=True), f"trial {a.trial}"
        # and the mirrored robot casts to the other side: action 1 (α + 90°) ↔ 2 (α − 90°)
        mirrored_action = np.array([0, 2, 1])[a.columns["action"][:-1].astype(int)]
        assert np.array_equal(b.columns["action"][:-1], mirrored_action), f"trial {a.trial}"
    assert len({r.outcome for r in original}) > 1 or any(r.success for r in original)
