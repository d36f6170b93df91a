"""The unicycle actuator: finite turn rate, convergence, arcs, batch subsets, fresh arrays."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit.types import Command
from oslkit_plugins.kinematic import KinematicActuator
from oslkit_plugins.turtlebot3.unicycle import UnicycleActuator, UnicycleConfig, wrap_angle


def test_turns_at_most_max_rate_per_step(build, stub_plume):
    act = build(UnicycleActuator, stub_plume(), dt_s=1.0)
    n = 7
    targets = np.linspace(-3.1, 3.1, n)
    state = act.reset(np.full((n, 2), 400.0), np.zeros(n))
    for _ in range(12):
        before = state.heading_rad
        state = act.apply(Command(targets, np.full(n, 0.1)), np.arange(n))
        turned = np.abs(wrap_angle(state.heading_rad - before))
        assert np.all(turned <= 0.3 * 1.0 + 1e-12)
    # a robot far off turns at the full rate in its first step
    act.reset(np.zeros((1, 2)), np.zeros(1))
    s = act.apply(Command(np.array([2.0]), np.array([0.1])), np.arange(1))
    assert s.heading_rad[0] == pytest.approx(0.3, abs=1e-9)


@pytest.mark.parametrize("rate,dt", [(0.3, 1.0), (0.6, 0.5), (1.0, 0.2)])
def test_converges_to_the_commanded_heading(build, stub_plume, rate, dt):
    act = build(UnicycleActuator, stub_plume(), dt_s=dt, max_angular_speed_radps=rate)
    n = 5
    target = np.array([np.pi / 2, -np.pi / 2, 3.0, -3.0, 0.2])
    state = act.reset(np.zeros((n, 2)), np.zeros(n))
    errors = []
    steps = int(np.ceil(np.pi / (rate * dt))) + 20
    for _ in range(steps):
        state = act.apply(Command(target, np.full(n, 0.05)), np.arange(n))
        errors.append(np.abs(wrap_angle(target - state.heading_rad)))
    errors = np.array(errors)
    assert np.all(errors[-1] < 1e-3)
    # monotone: the saturated controller never overshoots
    assert np.all(np.diff(errors, axis=0) <= 1e-12)


def test_straight_motion_matches_kinematic(build, stub_plume):
    plume = stub_plume()
    uni, kin = build(UnicycleActuator, plume), build(KinematicActuator, plume)
    n = 4
    start = np.array([[100.0, 0.0], [200.0, 50.0], [300.0, -40.0], [500.0, 10.0]])
    heading = np.array([0.0, 1.0, -2.0, np.pi / 2])
    a, b = uni.reset(start, heading), kin.reset(start, heading)
    speeds = np.array([0.1, 0.08, 0.22, 0.05])
    for _ in range(5):
        a = uni.apply(Command(heading, speeds), np.arange(n))
        b = kin.apply(Command(heading, speeds), np.arange(n))
    np.testing.assert_allclose(a.position, b.position, atol=1e-9)
    np.testing.assert_allclose(wrap_angle(a.heading_rad - b.heading_rad), 0.0, atol=1e-12)


def test_moves_on_an_arc_while_turning(build, stub_plume):
    """Turning at the full rate with speed v traces a circle of radius v / ω_max."""
    act = build(UnicycleActuator, stub_plume(), dt_s=1.0, substeps=4)
    act.reset(np.zeros((1, 2)), np.zeros(1))
    # command "behind on the left" keeps the robot turning left at ω_max for ~10 s
    state = None
    for _ in range(5):
        state = act.apply(Command(state.heading_rad + 3.0 if state else np.array([3.0]),
                                  np.array([0.1])), np.arange(1))
    theta = 1.5  # 5 s at 0.3 rad/s
    r = 0.1 / 0.3 / 0.01  # map units
    assert state.heading_rad[0] == pytest.approx(theta)
    np.testing.assert_allclose(state.position[0], [r * np.sin(theta), r * (1 - np.cos(theta))],
                               rtol=1e-9)


def test_speed_is_clipped_and_cosine_rule_turns_on_the_spot(build, stub_plume):
    act = build(UnicycleActuator, stub_plume(), max_linear_speed_mps=0.22)
    act.reset(np.zeros((1, 2)), np.zeros(1))
    s = act.apply(Command(np.zeros(1), np.array([1.0])), np.arange(1))
    assert s.position[0, 0] == pytest.approx(22.0)
    cos = build(UnicycleActuator, stub_plume(), turn_speed="cosine")
    cos.reset(np.zeros((1, 2)), np.zeros(1))
    s = cos.apply(Command(np.array([np.pi - 0.01]), np.array([0.1])), np.arange(1))
    np.testing.assert_allclose(s.position, 0.0, atol=1e-12)  # error > 90° all step: no motion


def test_only_agent_ids_move_and_arrays_are_fresh(build, stub_plume):
    act = build(UnicycleActuator, stub_plume())
    n = 5
    start = np.arange(n * 2, dtype=float).reshape(n, 2) * 10
    s0 = act.reset(start, np.zeros(n))
    pos0, head0 = s0.position.copy(), s0.heading_rad.copy()
    ids = np.array([1, 3])
    s1 = act.apply(Command(np.array([1.0, -1.0]), np.array([0.1, 0.1])), ids)
    still = np.array([0, 2, 4])
    np.testing.assert_array_equal(s1.position[still], start[still])
    np.testing.assert_array_equal(s1.heading_rad[still], 0.0)
    assert np.all(np.any(s1.position[ids] != start[ids], axis=1))
    assert np.all(s1.heading_rad[ids] != 0.0)
    # earlier states are never modified, and every step returns new arrays
    np.testing.assert_array_equal(s0.position, pos0)
    np.testing.assert_array_equal(s0.heading_rad, head0)
    s2 = act.apply(Command(np.zeros(n), np.full(n, 0.1)), np.arange(n))
    assert s2.position is not s1.position and s2.heading_rad is not s1.heading_rad
    assert not np.shares_memory(s2.position, s1.position)


@pytest.mark.parametrize("key,value,words", [
    ("max_angular_speed_radps", 0.0, "max_angular_speed_radps must be > 0"),
    ("max_angular_speed_radps", -0.3, "max_angular_speed_radps must be > 0"),
    ("heading_gain_per_s", 0.0, "heading_gain_per_s must be > 0"),
    ("max_linear_speed_mps", -1.0, "max_linear_speed_mps must be > 0"),
    ("substeps", 0, "substeps must be ≥ 1"),
])
def test_bad_config_values_are_rejected(key, value, words):
    with pytest.raises(ValueError, match=words):
        UnicycleConfig(**{key: value})
