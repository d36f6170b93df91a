"""The one stepper: the evaluation loop and the RL environment take the same step, so the veto
acts on both; the policy contract for model-based policies (observe, speed factors, the motion
model)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from oslkit.app import compose
from oslkit.hookspecs import hookimpl
from oslkit.interfaces import Policy
from oslkit.loop import run_batch
from oslkit.plugins import make_plugin_manager
from oslkit.session import Session
from oslkit.types import COMPASS, COMPASS8_STAY, ActionSet, Command, Decision


class EStop:
    """A safety monitor: every robot's speed is set to 0."""

    def __init__(self) -> None:
        self.calls = 0

    @hookimpl
    def override_command(self, observation, command):
        self.calls += 1
        return Command(command.heading_rad, np.zeros_like(command.speed_mps))


def _session_with(plugin, cache_dir, *overrides):
    pm = make_plugin_manager(plugins=[plugin])
    cfg = compose([f"cache_dir={cache_dir}", "output.progress=false", *overrides], pm=pm)
    return Session(cfg, pm=pm)


def test_the_veto_stops_robots_in_the_evaluation_loop(cache_dir):
    stop = EStop()
    with _session_with(stop, cache_dir, "episode.trials=3", "episode.time_limit_s=10") as s:
        results = s.run_trials()
    assert stop.calls == 10
    for r in results:
        assert r.outcome.value == "timeout" and r.distance_m == 0.0
        np.testing.assert_array_equal(r.trajectory, np.repeat(r.start[None], r.steps + 1, 0))


def test_the_veto_stops_robots_in_the_rl_environment(cache_dir):
    """A safety monitor must act on a robot driven through the Gymnasium/vector env too."""
    from oslkit_plugins.dqn.env import VectorOSLEnv

    stop = EStop()
    with _session_with(stop, cache_dir, "+experiment=train_dqn") as session:
        env = VectorOSLEnv(session, 4, seed=0)
        env.reset()
        before = env.actuator.state.position.copy()
        for _ in range(5):
            env.step(np.full(4, 2, dtype=np.int64))  # "right", at full speed
        after = env.actuator.state.position
        env.close()
    assert stop.calls == 5
    np.testing.assert_array_equal(after, before)


class ObservingPolicy(Policy):
    """Decides every N steps but counts every observation it is shown."""

    def __init__(self, config, context) -> None:
        super().__init__(config, context)
        self.observed: list[int] = []
        self.decided: list[int] = []

    def observe(self, obs):
        self.observed.append(obs.step)

    def decide(self, obs, encoded, retrieved):
        assert self.observed[-1] == obs.step  # observe comes first on a decision step
        self.decided.append(obs.step)
        return Decision(np.zeros(obs.batch_size, dtype=np.int64))


def test_a_policy_observes_every_step_while_deciding_every_third(make_session):
    session = make_session("episode.trials=2", "episode.time_limit_s=20",
                           "episode.decision_period_steps=3")
    policy = ObservingPolicy(None, None)
    pipeline = dataclasses.replace(session.pipeline, policy=policy)
    start, heading = session.start_poses()
    results = run_batch(pipeline, session.episode_spec(), start, heading, np.arange(2))
    steps = max(r.steps for r in results)
    assert policy.observed == list(range(steps))
    assert policy.decided == list(range(0, steps, 3))


def _one_step(make_session, actions, action_set, *overrides):
    session = make_session("episode.trials=3", "episode.start.mode=fixed",
                           "episode.start.positions=[[150,0],[150,30],[150,-30]]",
                           "motion.speed_rule=fixed", "motion.speed_mps=0.05", *overrides)

    class Fixed(Policy):
        def decide(self, obs, encoded, retrieved):
            return Decision(np.asarray(actions)[obs.agent_ids], action_set)

    pipeline = dataclasses.replace(session.pipeline, policy=Fixed(None, None))
    spec = dataclasses.replace(session.episode_spec(), max_steps=1)
    start, heading = session.start_poses()
    return run_batch(pipeline, spec, start, heading, np.arange(3)), start


def test_stay_and_eight_headings(make_session):
    results, start = _one_step(make_session, [8, 0, 2], COMPASS8_STAY)
    moved = np.array([r.final - r.start for r in results])
    np.testing.assert_allclose(moved[0], [0.0, 0.0])      # stay
    np.testing.assert_allclose(moved[1], [5.0, 0.0], atol=1e-12)  # east, 0.05 m in cm units
    np.testing.assert_allclose(moved[2], [0.0, 5.0], atol=1e-12)  # north
    assert results[0].columns["speed_mps"][0] == 0.0
    assert results[0].columns["command_heading_rad"][0] == results[0].columns["heading_rad"][0]


def test_speed_factors_scale_the_speed_rule(make_session):
    half = ActionSet("half", ("full", "half"), absolute_rad=(0.0, 0.0), speed_factors=(1.0, 0.5))
    results, _ = _one_step(make_session, [0, 1, 1], half)
    assert [r.columns["speed_mps"][0] for r in results] == [0.05, 0.025, 0.025]
    with pytest.raises(ValueError, match="one factor in \\[0, 1\\] per label"):
        ActionSet("bad", ("a",), absolute_rad=(0.0,), speed_factors=(2.0,))


class PredictingPolicy(Policy):
    """Asks the motion model where each of its actions would land; takes the first."""

    action_set = COMPASS

    def __init__(self, config, context) -> None:
        super().__init__(config, context)
        self.motion = context.motion
        self.predicted: dict[int, np.ndarray] = {}

    def decide(self, obs, encoded, retrieved):
        actions = np.full(obs.batch_size, 2, dtype=np.int64)  # right
        self.predicted[obs.step] = self.motion.predict(obs, actions, COMPASS).position
        return Decision(actions, COMPASS)


@pytest.mark.parametrize("actuator", ["kinematic", "unicycle"])
def test_the_motion_model_predicts_where_a_decision_period_lands(fake_plugin, cache_dir, actuator):
    pm = make_plugin_manager(plugins=[fake_plugin("test_predicting",
                                                  {"policy": {"predicting": PredictingPolicy}})])
    overrides = [f"cache_dir={cache_dir}", "output.progress=false", "policy=predicting",
                 f"actuator={actuator}", "episode.trials=2", "episode.time_limit_s=12",
                 "episode.decision_period_steps=3", "episode.start.mode=fixed",
                 "episode.start.positions=[[100,0],[120,40]]", "episode.start.heading_deg=90",
                 "motion.speed_rule=fixed"]
    with Session(compose(overrides, pm=pm), pm=pm) as session:
        results = session.run_trials()
        policy = session.pipeline.policy
    assert sorted(policy.predicted) == [0, 3, 6, 9]
    for step, predicted in policy.predicted.items():
        landed = np.array([r.trajectory[step + 3] for r in results])
        # kinematic: exact; unicycle: the same arcs, held for the period
        np.testing.assert_allclose(predicted, landed, atol=1e-9)
