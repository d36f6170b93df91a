"""The MQ-3 and WindSonic sensor models."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit.types import RobotState
from oslkit_plugins.turtlebot3.sensor_models import MQ3Config, MQ3Sensor, WindSonicAnemometer, WindSonicConfig


def _state(n: int, heading: float = 0.0, x: float = 300.0) -> RobotState:
    return RobotState(np.column_stack([np.full(n, x), np.linspace(-50, 50, n)]), np.full(n, heading))


def _series(sensor, plume, values, n=3, channel="concentration"):
    sensor.reset(n)
    out = []
    for k, c in enumerate(values):
        plume.c = c
        out.append(sensor.read(_state(n), k, np.arange(n))[channel])
    return np.array(out)


# ---------------------------------------------------------------------------- mq3
@pytest.mark.parametrize("tau,dt", [(2.0, 1.0), (5.0, 0.5), (0.7, 0.25)])
def test_mq3_step_response_is_first_order(build, stub_plume, tau, dt):
    plume = stub_plume(scale=2.0)
    mq3 = build(MQ3Sensor, plume, dt_s=dt, tau_rise_s=tau, tau_decay_s=None, noise_std_counts=0,
                span_counts=800.0, baseline_counts=100.0, adc_max_counts=4095)
    counts = _series(mq3, plume, [2.0] * 40)[:, 0]
    t = dt * np.arange(1, 41)
    expected = 800.0 * (1.0 - np.exp(-t / tau))
    np.testing.assert_allclose(counts, expected, atol=0.5)  # whole counts


def test_mq3_recovers_more_slowly_than_it_responds(build, stub_plume):
    plume = stub_plume()
    mq3 = build(MQ3Sensor, plume, tau_rise_s=1.0, tau_decay_s=4.0, noise_std_counts=0,
                span_counts=500.0, adc_max_counts=4095)
    series = _series(mq3, plume, [1.0] * 30 + [0.0] * 8)[:, 0]
    assert series[29] == pytest.approx(500.0, abs=0.5)
    # after the plume is gone, the gap closes with the recovery constant
    expected = 500.0 * np.exp(-np.arange(1, 9) / 4.0)
    np.testing.assert_allclose(series[30:], expected, atol=0.5)
    rise = series[:8]
    np.testing.assert_allclose(rise, 500.0 * (1 - np.exp(-np.arange(1, 9) / 1.0)), atol=0.5)


def test_mq3_baseline_raw_counts_and_norm(build, stub_plume):
    plume = stub_plume(c=0.0)
    mq3 = build(MQ3Sensor, plume, baseline_counts=137.0, noise_std_counts=0, tau_rise_s=0)
    mq3.reset(4)
    out = mq3.read(_state(4), 0, np.arange(4))
    np.testing.assert_array_equal(out["gas_adc_counts"], 137.0)
    np.testing.assert_array_equal(out["concentration"], 0.0)
    plume.c = 0.5  # half the plume's scale: half the span above the baseline, c_norm 0.5
    out = mq3.read(_state(4), 1, np.arange(4))
    np.testing.assert_array_equal(out["gas_adc_counts"], 137.0 + 300.0)
    np.testing.assert_array_equal(out["concentration"], 300.0)
    np.testing.assert_allclose(out["concentration_norm"], 0.5)
    assert "neighborhood" not in out


def test_mq3_clips_to_the_adc_range(build, stub_plume):
    plume = stub_plume(c=10.0)
    mq3 = build(MQ3Sensor, plume, adc_max_counts=1023, baseline_counts=100, span_counts=600,
                tau_rise_s=0, noise_std_counts=50.0)
    mq3.reset(200)
    out = mq3.read(_state(200), 0, np.arange(200))
    np.testing.assert_array_equal(out["gas_adc_counts"], 1023.0)
    np.testing.assert_array_equal(out["concentration_norm"], 1.0)
    plume.c = 0.0
    low = build(MQ3Sensor, plume, baseline_counts=0.0, noise_std_counts=20.0, tau_rise_s=0)
    low.reset(500)
    raw = low.read(_state(500), 0, np.arange(500))["gas_adc_counts"]
    assert raw.min() == 0.0 and raw.max() > 0 and np.all(raw == np.rint(raw))


def test_mq3_reset_clears_the_filter_state(build, stub_plume):
    plume = stub_plume()
    mq3 = build(MQ3Sensor, plume, noise_std_counts=0, tau_rise_s=3.0)
    first = _series(mq3, plume, [1.0] * 5)
    again = _series(mq3, plume, [1.0] * 5)  # _series resets before reading
    np.testing.assert_array_equal(first, again)
    assert first[0, 0] < first[-1, 0]


def test_mq3_state_is_per_robot(build, stub_plume):
    plume = stub_plume(c=1.0)
    mq3 = build(MQ3Sensor, plume, noise_std_counts=0, tau_rise_s=2.0)
    mq3.reset(4)
    for k in range(3):  # only robots 0 and 2 are read (the others finished)
        mq3.read(_state(2), k, np.array([0, 2]))
    out = mq3.read(_state(4), 3, np.arange(4))["concentration"]
    assert out[0] == out[2] > out[1] == out[3] > 0


def test_mq3_noise_is_seeded(build, stub_plume):
    def reading(seed):
        plume = stub_plume(c=0.3)
        mq3 = build(MQ3Sensor, plume, seed=seed, noise_std_counts=5.0)
        mq3.reset(50)
        return mq3.read(_state(50), 0, np.arange(50))["gas_adc_counts"]

    np.testing.assert_array_equal(reading(1), reading(1))
    assert not np.array_equal(reading(1), reading(2))
    assert 2.0 < np.std(reading(3)) < 8.0


@pytest.mark.parametrize("kwargs,words", [
    ({"tau_rise_s": -1.0}, "tau_rise_s is a time constant and must be ≥ 0"),
    ({"tau_decay_s": -0.5}, "tau_decay_s is a time constant and must be ≥ 0"),
    ({"adc_max_counts": 0}, "adc_max_counts must be ≥ 1"),
    ({"baseline_counts": 2000.0}, "baseline_counts must lie in the ADC range 0…1023"),
    ({"span_counts": 0.0}, "span_counts must be > 0"),
    ({"noise_std_counts": -1.0}, "noise_std_counts must be ≥ 0"),
])
def test_mq3_bad_config_values_are_rejected(kwargs, words):
    with pytest.raises(ValueError, match=words):
        MQ3Config(**kwargs)


# ---------------------------------------------------------------------------- windsonic
def _sonic(build, plume, seed=0, **kw):
    kw.setdefault("apparent_wind", False)
    s = build(WindSonicAnemometer, plume, seed=seed, **kw)
    return s


def test_windsonic_reports_no_direction_below_its_threshold(build, stub_plume):
    plume = stub_plume(uv=(0.04, 0.0))
    sonic = _sonic(build, plume, direction_noise_deg=0, speed_noise_fraction=0)
    sonic.reset(3)
    out = sonic.read(_state(3), 0, np.arange(3))
    assert np.all(np.isnan(out["wind_u"])) and np.all(np.isnan(out["wind_v"]))
    assert np.all(np.isnan(out["wind_direction_sensor_deg"]))
    np.testing.assert_allclose(out["wind_speed_mps"], 0.04)
    plume.uv = (0.06, 0.0)
    out = sonic.read(_state(3), 1, np.arange(3))
    np.testing.assert_allclose(out["wind_u"], 0.06)
    np.testing.assert_allclose(out["wind_v"], 0.0, atol=1e-12)


def test_windsonic_nan_wind_keeps_the_heading(build, stub_plume):
    """The loop keeps the robot's heading where the anemometer reports no wind."""
    from oslkit.config import MotionConfig
    from oslkit.motion import command_for
    from oslkit.testing import make_observation
    from oslkit.types import Decision
    import dataclasses

    obs = make_observation(2)
    obs = dataclasses.replace(obs, wind_u=np.array([np.nan, 0.5]), wind_v=np.array([np.nan, 0.0]),
                              heading_rad=np.array([1.2, 1.2]))
    cmd = command_for(Decision(np.array([0, 0])), obs, MotionConfig())
    assert cmd.heading_rad[0] == pytest.approx(1.2) and cmd.heading_rad[1] == pytest.approx(np.pi)


def test_windsonic_noise_statistics(build, stub_plume):
    plume = stub_plume(uv=(0.0, 1.0))
    sonic = _sonic(build, plume, seed=3)  # datasheet defaults: 2 %, 3°
    n = 20000
    sonic.reset(n)
    out = sonic.read(_state(n, heading=0.4), 0, np.arange(n))
    speed = out["wind_speed_mps"]
    assert speed.mean() == pytest.approx(1.0, abs=0.002)
    assert speed.std() == pytest.approx(0.02, rel=0.1)
    direction = np.rad2deg(np.arctan2(out["wind_v"], out["wind_u"]))
    assert direction.mean() == pytest.approx(90.0, abs=0.1)
    assert direction.std() == pytest.approx(3.0, rel=0.1)
    plain = _sonic(build, plume, seed=4, direction_noise_deg=0, speed_noise_fraction=0)
    plain.reset(5)
    clean = plain.read(_state(5), 0, np.arange(5))
    np.testing.assert_allclose(clean["wind_v"], 1.0)
    np.testing.assert_allclose(clean["wind_u"], 0.0, atol=1e-12)


def test_windsonic_resolution(build, stub_plume):
    plume = stub_plume(uv=(0.6, 0.35))
    sonic = _sonic(build, plume, seed=5)
    n = 500
    sonic.reset(n)
    heading = 0.7
    out = sonic.read(_state(n, heading=heading), 0, np.arange(n))
    speed, direction = out["wind_speed_mps"], out["wind_direction_sensor_deg"]
    np.testing.assert_allclose(speed * 100, np.rint(speed * 100), atol=1e-9)
    np.testing.assert_allclose(direction, np.rint(direction), atol=1e-9)
    assert np.all((direction >= 0) & (direction < 360))
    # the world-frame wind is rebuilt from the quantised instrument output
    toward = np.arctan2(out["wind_v"], out["wind_u"])
    rebuilt = (np.rad2deg(heading - toward) + 180.0) % 360.0
    np.testing.assert_allclose(np.cos(np.deg2rad(rebuilt - direction)), 1.0, atol=1e-9)
    assert len(np.unique(speed)) < 30  # quantised to 0.01 m/s around 0.69 ± 2 %


def test_windsonic_sensor_frame_direction(build, stub_plume):
    """The instrument's direction: where the wind comes from, clockwise from the robot's front."""
    plume = stub_plume(uv=(1.0, 0.0))
    sonic = _sonic(build, plume, direction_noise_deg=0, speed_noise_fraction=0)
    sonic.reset(1)
    assert sonic.read(_state(1, heading=0.0), 0, np.arange(1))["wind_direction_sensor_deg"][0] == 180
    # wind toward +x, robot facing +x: from behind (180°); facing +y: from its left (270°)
    assert sonic.read(_state(1, heading=np.pi / 2), 0, np.arange(1))[
        "wind_direction_sensor_deg"][0] == 270


def test_windsonic_apparent_wind(build, stub_plume):
    plume = stub_plume(uv=(0.5, 0.0))
    sonic = build(WindSonicAnemometer, plume, apparent_wind=True, direction_noise_deg=0,
                  speed_noise_fraction=0, speed_resolution_mps=0, direction_resolution_deg=0)
    sonic.reset(2)
    start = RobotState(np.array([[300.0, 0.0], [300.0, 0.0]]), np.zeros(2))
    first = sonic.read(start, 0, np.arange(2))
    np.testing.assert_allclose(first["wind_u"], 0.5)  # at rest
    # robot 0 moved 10 cm along +y in 1 s (casting at 0.1 m/s), robot 1 stayed
    moved = RobotState(np.array([[300.0, 10.0], [300.0, 0.0]]), np.zeros(2))
    out = sonic.read(moved, 1, np.arange(2))
    np.testing.assert_allclose(out["wind_u"], [0.5, 0.5])
    np.testing.assert_allclose(out["wind_v"], [-0.1, 0.0], atol=1e-12)


@pytest.mark.parametrize("kwargs,words", [
    ({"speed_noise_fraction": -0.1}, "speed_noise_fraction must be ≥ 0"),
    ({"min_speed_mps": -0.05}, "min_speed_mps must be ≥ 0"),
    ({"direction_resolution_deg": -1.0}, "direction_resolution_deg must be ≥ 0"),
])
def test_windsonic_bad_config_values_are_rejected(kwargs, words):
    with pytest.raises(ValueError, match=words):
        WindSonicConfig(**kwargs)
