"""Motion (paper Eqs. 3-5 and 7) and the chemical sensor, against hand-computed numbers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from oslkit.config import MotionConfig, SpeedRule
from oslkit.interfaces import BuildContext, PlumeSource
from oslkit.motion import command_for
from oslkit.types import COMPASS, WIND_RELATIVE, Command, Decision, Observation, SearchArea
from oslkit_plugins.kinematic import KinematicActuator, KinematicConfig
from oslkit_plugins.sensors import ChemicalConfig, ChemicalSensor


def obs_of(wind_u, wind_v, *, c=None, c_norm=None, heading=None) -> Observation:
    u, v = np.asarray(wind_u, float), np.asarray(wind_v, float)
    n = len(u)
    c = np.zeros(n) if c is None else np.asarray(c, float)
    c_norm = np.zeros(n) if c_norm is None else np.asarray(c_norm, float)
    heading = np.zeros(n) if heading is None else np.asarray(heading, float)
    return Observation(step=0, time_s=0.0, agent_ids=np.arange(n), position=np.zeros((n, 2)),
                       heading_rad=heading, concentration=c, concentration_norm=c_norm,
                       wind_u=u, wind_v=v)


def same_angle(a, b_deg) -> bool:
    b = np.deg2rad(np.asarray(b_deg, float))
    return np.allclose(np.cos(a), np.cos(b), atol=1e-12) and np.allclose(np.sin(a), np.sin(b),
                                                                          atol=1e-12)


# wind (u, v) and α = atan2(v, u) in degrees, the direction the wind blows toward
WINDS = [((1.0, 0.0), 0.0), ((0.0, 1.0), 90.0), ((-2.0, 0.0), 180.0), ((0.5, 0.5), 45.0),
         ((0.3, -0.3), -45.0), ((-1.0, -1.0), -135.0)]


@pytest.mark.parametrize("action,offset_deg", [(0, 180.0), (1, 90.0), (2, -90.0)])
def test_heading_of_wind_relative_actions(action, offset_deg):
    u = [w[0][0] for w in WINDS]
    v = [w[0][1] for w in WINDS]
    alpha = np.array([w[1] for w in WINDS])
    decision = Decision(np.full(len(u), action, dtype=np.int64), WIND_RELATIVE)
    cmd = command_for(decision, obs_of(u, v), MotionConfig())
    assert same_angle(cmd.heading_rad, alpha + offset_deg)


def test_surge_points_into_the_wind():
    # wind along +x: the surge heads along -x, the paper's cast along +y
    cmd = command_for(Decision(np.array([0, 1]), WIND_RELATIVE), obs_of([0.5, 0.5], [0, 0]),
                      MotionConfig())
    assert np.allclose(np.cos(cmd.heading_rad), [-1, 0], atol=1e-12)
    assert np.allclose(np.sin(cmd.heading_rad), [0, 1], atol=1e-12)


def test_compass_actions_ignore_the_wind():
    cmd = command_for(Decision(np.array([0, 1, 2, 3]), COMPASS),
                      obs_of([1, -1, 0.2, 3], [0.3, 2, -1, 0]), MotionConfig())
    assert same_angle(cmd.heading_rad, [180, -90, 0, 90])


def test_no_wind_keeps_the_heading():
    heading = np.array([0.3, -2.0])
    cmd = command_for(Decision(np.array([0, 1]), WIND_RELATIVE),
                      obs_of([np.nan, 1.0], [np.nan, 0.0], heading=heading), MotionConfig())
    assert cmd.heading_rad[0] == pytest.approx(0.3)
    assert same_angle(cmd.heading_rad[1:], [90])


def test_adaptive_speed_eq3():
    c_norm = [0.0, 0.3, 0.5, 0.95, 1.0]
    cmd = command_for(Decision(np.zeros(5, dtype=np.int64)), obs_of(np.ones(5), np.zeros(5),
                      c_norm=c_norm), MotionConfig(speed_mps=0.04))
    assert cmd.speed_mps == pytest.approx([0.04, 0.028, 0.02, 0.004, 0.004])


def test_adaptive_speed_floor_is_configurable():
    cmd = command_for(Decision(np.zeros(2, dtype=np.int64)),
                      obs_of([1, 1], [0, 0], c_norm=[0.9, 0.7]),
                      MotionConfig(speed_mps=0.1, min_speed_fraction=0.25))
    assert cmd.speed_mps == pytest.approx([0.025, 0.03])


def test_fixed_speed():
    cmd = command_for(Decision(np.zeros(3, dtype=np.int64)),
                      obs_of([1, 1, 1], [0, 0, 0], c=[0, 5, 50], c_norm=[0, 0.5, 1]),
                      MotionConfig(speed_mps=0.04, speed_rule=SpeedRule.fixed))
    assert cmd.speed_mps == pytest.approx([0.04, 0.04, 0.04])


def test_threshold_speed_eq7():
    motion = MotionConfig(speed_mps=0.04, speed_rule=SpeedRule.threshold,
                          concentration_threshold=1.0, low_speed_mps=0.08)
    cmd = command_for(Decision(np.zeros(4, dtype=np.int64)),
                      obs_of(np.ones(4), np.zeros(4), c=[0.5, 0.999, 1.0, 2.0],
                             c_norm=[0.9, 0.9, 0.1, 0.1]), motion)
    assert cmd.speed_mps == pytest.approx([0.08, 0.08, 0.04, 0.04])


def actuator(dt_s: float = 1.0, unit_m: float = 0.01) -> KinematicActuator:
    plume = SimpleNamespace(area=SearchArea(0, 200, -110, 110, 2, 12, unit_m))
    ctx = BuildContext(slot="actuator", rng=np.random.default_rng(0), dt_s=dt_s,
                       components={"plume_source": plume})
    return KinematicActuator(KinematicConfig(), ctx)


def test_kinematic_step_eq5():
    act = actuator(dt_s=1.0, unit_m=0.01)
    s0 = act.reset(np.array([[100.0, 0.0], [50.0, 50.0], [10.0, -10.0]]), np.zeros(3))
    s1 = act.apply(Command(np.array([np.pi, np.pi / 2, np.pi / 4]), np.array([0.04, 0.02, 0.04])),
                   np.arange(3))
    # 0.04 m/s · 1 s / 0.01 m = 4 units; 0.02 → 2 units; 4 units at 45° → 2√2 each way
    assert s1.position == pytest.approx(np.array([[96.0, 0.0], [50.0, 52.0],
                                                  [10 + 2 * 2 ** 0.5, -10 + 2 * 2 ** 0.5]]))
    assert s1.heading_rad == pytest.approx([np.pi, np.pi / 2, np.pi / 4])
    assert s0.position.tolist() == [[100.0, 0.0], [50.0, 50.0], [10.0, -10.0]]  # not modified


def test_kinematic_step_scales_with_dt_and_unit():
    act = actuator(dt_s=0.5, unit_m=0.02)
    act.reset(np.array([[0.0, 0.0]]), np.zeros(1))
    s = act.apply(Command(np.array([0.0]), np.array([0.08])), np.arange(1))
    assert s.position == pytest.approx(np.array([[2.0, 0.0]]))  # 0.08 · 0.5 / 0.02


def test_kinematic_moves_only_the_commanded_robots():
    act = actuator()
    act.reset(np.array([[100.0, 0.0], [50.0, 50.0], [10.0, -10.0]]), np.zeros(3))
    s = act.apply(Command(np.array([-np.pi / 2]), np.array([0.04])), np.array([1]))
    assert s.position == pytest.approx(np.array([[100.0, 0.0], [50.0, 46.0], [10.0, -10.0]]))
    assert s.heading_rad == pytest.approx([0.0, -np.pi / 2, 0.0])


class SquarePlume(PlumeSource):
    """c = x² on a unit grid: the 3×3 mean at x0 is x0² + 2/3, unlike the centre value."""

    scale = 10.0

    @property
    def area(self):
        return SearchArea(-50, 50, -50, 50, 0, 0)

    @property
    def concentration_scale(self):
        return self.scale

    def concentration(self, xy, step):
        return xy[:, 0] ** 2

    def wind(self, xy, step):
        return np.tile([0.5, 0.0], (len(xy), 1))


def test_chemical_sensor_normalises_the_neighbourhood_mean():
    from oslkit.types import RobotState

    plume = SquarePlume(None, BuildContext(slot="plume_source", rng=np.random.default_rng(0)))
    ctx = BuildContext(slot="sensors.chemical", rng=np.random.default_rng(0),
                       components={"plume_source": plume})
    sensor = ChemicalSensor(ChemicalConfig(), ctx)
    xy = np.array([[0.0, 3.0], [2.0, 0.0], [-1.0, 5.0], [4.0, 0.0]])
    out = sensor.read(RobotState(xy, np.zeros(4)), 0, np.arange(4))
    # 3×3 means: 2/3, 4 + 2/3, 1 + 2/3, 16 + 2/3; / 10, clipped to [0, 1]
    assert out["concentration_norm"] == pytest.approx([2 / 30, 14 / 30, 5 / 30, 1.0])
    assert out["concentration"] == pytest.approx([0.0, 4.0, 1.0, 16.0])
    assert out["neighborhood"].shape == (4, 3, 3)
    assert np.array_equal(out["neighborhood"][:, 1, 1], out["concentration"])
    assert out["neighborhood"][1] == pytest.approx(np.tile([1.0, 4.0, 9.0], (3, 1)))


def test_chemical_sensor_on_the_wind_tunnel(make_session):
    from oslkit.types import RobotState

    session = make_session()
    plume = session.pipeline.plume_source
    sensor = session.pipeline.sensors["chemical"]
    conc = plume.concentration_frames
    # positions on cell centres in the plume, so the readings are not all zero
    iy, ix = np.nonzero(conc[3] > 0)
    pick = np.linspace(0, len(iy) - 1, 25).astype(int)
    x, y, _ = plume.concentration_map(3)
    xy = np.stack([x[ix[pick]], y[iy[pick]]], axis=1)
    out = sensor.read(RobotState(xy, np.zeros(len(xy))), 3, np.arange(len(xy)))
    assert np.array_equal(out["concentration"], conc[3][iy[pick], ix[pick]].astype(float))
    assert np.array_equal(out["neighborhood"][:, 1, 1], out["concentration"])
    expected = np.clip(out["neighborhood"].mean(axis=(1, 2)) / plume.concentration_scale, 0, 1)
    assert out["concentration_norm"] == pytest.approx(expected)
    assert np.all((out["concentration_norm"] >= 0) & (out["concentration_norm"] <= 1))
    assert out["concentration"].max() > 0
