"""Safety monitors act in the RL environment exactly as in an evaluation run (issue 20, part 1).

Both go through one run lifecycle (:mod:`oslkit.lifecycle`): the core geofence
(``episode.geofence_margin_m``), every plugin's ``on_run_start`` / ``on_run_end`` (where a monitor
arms and disarms itself) and the ``override_command`` veto. The third-party monitor here is a real
plugin found through an ``oslkit`` entry point of a distribution on ``sys.path``, as a
stranger's would be; ``gym.make_vec`` composes its own session and plugin manager.
"""

from __future__ import annotations

import importlib
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the Gymnasium interface needs gymnasium: "
                                              "pip install 'oslkit[rl]'")

from oslkit.errors import TrialAborted  # noqa: E402
from oslkit.lifecycle import RunLifecycle  # noqa: E402
from oslkit.plugins import make_plugin_manager  # noqa: E402
from oslkit.records import RunInfo  # noqa: E402
from oslkit.stepper import ContractError  # noqa: E402
from oslkit.types import SearchArea  # noqa: E402
from oslkit_plugins.dqn import gym as oslgym  # noqa: E402
from oslkit_plugins.dqn.env import OUTCOME_NAMES  # noqa: E402

from oslkit import hookimpl  # noqa: E402

LEFT, DOWN, RIGHT, UP = range(4)

#: the original map is x 0…200 cm: a 0.5 m margin puts the fence at x = 150
FENCE_X = 150.0


@pytest.fixture
def base(cache_dir: Path) -> list[str]:
    return [f"cache_dir={cache_dir}", "output.progress=false", "+experiment=original_moth"]


@pytest.fixture
def at_146(base: list[str]) -> list[str]:
    """Every episode starts at (146, 0), 4 cm from a fence at x = 150."""
    return base + ["episode.start.mode=fixed", "episode.start.positions=[[146,0]]"]


def _walk_right(envs, steps: int = 5) -> tuple[list[float], list[dict]]:
    """x of env 0 after each of ``steps`` steps of "right" (before any auto-reset), and the
    final_info of each step where env 0 ended."""
    xs, ends = [], []
    envs.reset(seed=0)
    sim = envs.unwrapped.simulator
    for _ in range(steps):
        before = sim.actuator.state.position[0, 0]
        _, _, term, trunc, info = envs.step(np.full(envs.num_envs, RIGHT))
        if term[0] or trunc[0]:
            ends.append({k: v[0] for k, v in info["final_info"].items() if not k.startswith("_")})
            xs.append(before)  # ended where it stood: the robot was not moved
        else:
            xs.append(sim.actuator.state.position[0, 0])
    return xs, ends


# ---------------------------------------------------------------------------- the core geofence
def test_without_a_fence_the_robot_walks_past_x_150(at_146):
    envs = gym.make_vec(oslgym.ENV_ID, num_envs=4, overrides=at_146)
    try:
        xs, ends = _walk_right(envs)
    finally:
        envs.close()
    assert max(xs) > FENCE_X + 2
    assert not ends


def test_the_core_geofence_ends_an_env_episode_before_the_fence(at_146):
    envs = gym.make_vec(oslgym.ENV_ID, num_envs=4,
                        overrides=at_146 + ["episode.geofence_margin_m=0.5"])
    try:
        xs, ends = _walk_right(envs)
    finally:
        envs.close()
    assert max(xs) <= FENCE_X + 1e-9, xs
    assert ends, "the fence never ended an episode"
    assert OUTCOME_NAMES[int(ends[0]["outcome"])] == "out_of_bounds"
    assert not ends[0]["success"]


def test_the_env_checks_its_starts_against_the_geofence(base):
    with pytest.raises(Exception, match="geofence"):
        gym.make_vec(oslgym.ENV_ID, num_envs=2,
                     overrides=base + ["episode.start.mode=fixed",
                                       "episode.start.positions=[[160,0]]",
                                       "episode.geofence_margin_m=0.5"])


def test_the_fence_ends_only_the_rows_it_names(base):
    """Row 0 at the fence ends; row 1, far from it, takes its step in the same env step."""
    envs = oslgym.OSLVectorEnv(2, base + ["episode.start.mode=fixed",
                                          "episode.start.positions=[[149,0]]",
                                          "episode.geofence_margin_m=0.5"])
    try:
        envs.reset(seed=0)
        sim = envs.simulator
        sim.actuator.reset(np.array([[149.0, 0.0], [100.0, 0.0]]), np.zeros(2))
        sim._last = sim._stepper.sense(sim.actuator.state, 0, np.arange(2))
        _, reward, term, _, info = envs.step(np.array([RIGHT, RIGHT]))
        assert term.tolist() == [True, False]
        assert sim.actuator.state.position[1, 0] > 100.0  # row 1 moved
        assert reward[0] == pytest.approx(-100.0)  # Eq. 6's failure
        assert OUTCOME_NAMES[int(info["final_info"]["outcome"][0])] == "out_of_bounds"
    finally:
        envs.close()


# ---------------------------------------------------------------------------- a plugin's monitor
ESTOP = '''
"""A third-party e-stop: armed at on_run_start (it records the run), zero speed while armed."""
import numpy as np
from oslkit import hookimpl
from oslkit.errors import TrialAborted
from oslkit.types import Command

calls = []
armed = []
mode = ["clamp"]  # "abort": end the first robot's trial instead


@hookimpl
def on_run_start(run):
    calls.append(("start", run.mode, sorted(run.components)))
    armed.append(run)


@hookimpl
def override_command(observation, command):
    if not armed:
        return None
    if mode[0] == "abort":
        raise TrialAborted("e-stop pressed", agent_ids=observation.agent_ids[:1])
    return Command(heading_rad=command.heading_rad, speed_mps=np.zeros_like(command.speed_mps))


@hookimpl
def on_run_end(run, results, interrupted):
    calls.append(("end", run.mode, interrupted))
    armed.clear()
'''


@pytest.fixture
def estop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The e-stop installed as its own distribution (a dist-info with an ``oslkit`` entry point
    on sys.path): found by every new plugin manager, gone after the test."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "third_party_estop.py").write_text(textwrap.dedent(ESTOP))
    info = site / "third_party_estop-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: third-party-estop\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text("[oslkit]\nestop = third_party_estop\n")
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    module = importlib.import_module("third_party_estop")
    yield module
    sys.modules.pop("third_party_estop", None)
    importlib.invalidate_caches()


def test_a_plugins_monitor_is_armed_in_the_env_and_stops_the_robots(at_146, estop):
    envs = gym.make_vec(oslgym.ENV_ID, num_envs=4, overrides=at_146)
    try:
        envs.reset(seed=0)
        start = envs.unwrapped.simulator.actuator.state.position.copy()
        for _ in range(5):
            envs.step(np.full(4, RIGHT))
        moved = np.abs(envs.unwrapped.simulator.actuator.state.position - start).max()
    finally:
        envs.close()
    assert moved < 1e-9
    assert estop.calls[0][:2] == ("start", "environment")
    assert "sensors.chemical" in estop.calls[0][2] and "policy" not in estop.calls[0][2]
    assert estop.calls[-1] == ("end", "environment", False)
    assert not estop.armed  # disarmed by on_run_end


def test_the_same_monitor_acts_in_an_evaluation_run(at_146, estop, make_session):
    session = make_session(*at_146[2:], "episode.trials=2", "episode.time_limit_s=2")
    results = session.run_trials()
    assert [r.distance_m for r in results] == [0.0, 0.0]
    assert [c[:2] for c in estop.calls] == [("start", "evaluation"), ("end", "evaluation")]


def test_a_monitors_abort_ends_an_env_episode_as_aborted(at_146, estop):
    estop.mode[0] = "abort"
    env = gym.make(oslgym.ENV_ID, overrides=at_146)
    try:
        env.reset(seed=0)
        _, reward, terminated, truncated, info = env.step(RIGHT)
    finally:
        env.close()
    assert terminated and not truncated
    assert info["outcome"] == "aborted"
    assert reward == pytest.approx(-100.0)


# ---------------------------------------------------------------------------- the lifecycle
class _Recorder:
    def __init__(self, fail_at_end: bool = False) -> None:
        self.calls: list[str] = []
        self.fail_at_end = fail_at_end

    @hookimpl
    def on_run_start(self, run) -> None:
        self.calls.append("start")

    @hookimpl
    def on_run_end(self, run, results, interrupted) -> None:
        self.calls.append(f"end interrupted={interrupted}")
        if self.fail_at_end:
            raise RuntimeError("recorder broke")


def _info() -> RunInfo:
    return RunInfo(config={}, run_dir=None, area=SearchArea(0, 1, 0, 1, 0.5, 0.5, 1.0),
                   n_trials=0, mode="environment")


def test_lifecycle_unregisters_its_observers_even_when_on_run_end_raises():
    pm = make_plugin_manager(load_entry_points=False)
    recorder = _Recorder(fail_at_end=True)
    life = RunLifecycle(pm, _info(), [recorder])
    life.start()
    assert pm.is_registered(recorder)
    with pytest.raises(RuntimeError, match="recorder broke"):
        life.end()
    assert not pm.is_registered(recorder)
    life.end()  # a second end does nothing
    assert recorder.calls == ["start", "end interrupted=False"]


def test_lifecycle_leaves_an_observer_registered_before_it_alone():
    pm = make_plugin_manager(load_entry_points=False)
    recorder = _Recorder()
    pm.register(recorder)
    with RunLifecycle(pm, _info(), [recorder]):
        pass
    assert pm.is_registered(recorder)
    assert recorder.calls == ["start", "end interrupted=False"]


def test_an_abort_naming_rows_that_are_not_active_is_a_contract_error(base, make_session):
    from oslkit_plugins.dqn.env import VectorOSLEnv

    class Bad:
        @hookimpl
        def override_command(self, observation, command):
            raise TrialAborted("bad", agent_ids=[7])

    session = make_session(*base[2:])
    session.pm.register(Bad())
    env = VectorOSLEnv(session, 2)
    try:
        env.reset(seed=0)
        with pytest.raises(ContractError, match=r"rows \[7\]"):
            env.step(np.array([RIGHT, RIGHT]))
    finally:
        env.close()
