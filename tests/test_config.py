"""Config composition: every shipped experiment and policy option composes and builds."""

from __future__ import annotations

from importlib import resources

import glob
import os
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from oslkit.app import compose
from oslkit.errors import ConfigError
from oslkit.interfaces import Actuator, PlumeSource, Policy


def shipped(group: str) -> list[str]:
    """Option names of a config group in the installed package ``oslkit.conf``."""
    folder = resources.files("oslkit.conf") / group
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def shipped_yaml(group: str, name: str):
    return OmegaConf.create((resources.files("oslkit.conf") / group / f"{name}.yaml").read_text())


EXPERIMENTS = shipped("experiment")
#: this repository's development copy of measured PIV files (users give their own path)
SHARED_PIV = Path(__file__).resolve().parents[2] / "shared" / "data" / "piv"
#: the experiments that ask for measured files, and which folder of SHARED_PIV they are
MEASURED = {"jet_moth": "pivmat_jet"}
POLICY_OPTIONS = shipped("policy")


def test_the_package_ships_experiments():
    assert {"original_moth", "flipped_moth"} <= set(EXPERIMENTS)


@pytest.fixture(scope="module")
def small_memories(tmp_path_factory):
    """Where this module builds the memories that experiments build on first use, smaller."""
    return tmp_path_factory.mktemp("memories")


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_composes_and_builds(make_session, name, small_memories):
    given = []
    plume = shipped_yaml("experiment", name).get("plume_source") or {}
    if plume.get("data_help") and not plume.get("path"):
        # an experiment on measured files the user gives (jet_moth): this repository's
        # development copy of them
        measured = SHARED_PIV / MEASURED.get(name, f"(no development copy for {name})")
        if not measured.exists():
            pytest.skip(f"{name} needs measured files that are not here: {measured}")
        given = [f"plume_source.path={measured}"]
    session = make_session(f"+experiment={name}", *given)
    shorter = []
    if session.cfg.policy.get("train_if_missing"):
        # building a DQN experiment trains its snapshot first (1000-5000 episodes, 20-40 s
        # each): what is tested here is that it composes and builds, so train a short one
        shorter.append("policy.episodes=4")
    retriever = session.cfg.get("retriever") or {}
    if retriever.get("build_overrides") and not os.path.exists(retriever.path):
        # the same for a memory built on first use (the arena's: 20 teacher episodes, ~20 s):
        # built from 2 episodes, once for the experiments that share it, outside the shared cache
        steps = ",".join(f'"{o}"' for o in [*retriever.build_overrides, "episode.trials=2"])
        path = small_memories / os.path.basename(str(retriever.path))
        shorter += [f"retriever.path={path}", f"retriever.build_overrides=[{steps}]"]
    if shorter:
        session.close()
        session = make_session(f"+experiment={name}", *shorter, *given)
    assert session.cfg.experiment == name  # every experiment labels its results
    data = session.cfg.plume_source.get("path")
    if data and not glob.glob(str(data)) and not os.path.exists(str(data)):
        pytest.skip(f"{name} reads measured data that is not here: {data}")
    pipeline = session.pipeline
    assert isinstance(pipeline.plume_source, PlumeSource)
    assert isinstance(pipeline.policy, Policy)
    assert isinstance(pipeline.actuator, Actuator)
    assert set(pipeline.sensors) >= {"chemical", "anemometer"}
    # what the experiment file sets is what the composed config holds
    own = OmegaConf.to_container(shipped_yaml("experiment", name), resolve=False)
    for key in ("episode", "plume_source"):
        raw = OmegaConf.to_container(session.cfg[key], resolve=False)
        for sub, value in (own.get(key) or {}).items():
            if given and (key, sub) == ("plume_source", "path"):
                continue  # given on the command line above
            # an interpolation (`${llm_backend.decision_period_steps}`) is compared unresolved
            got = raw[sub] if isinstance(value, str) and "${" in value else session.cfg[key][sub]
            assert got == value, f"{name}: {key}.{sub}"


@pytest.mark.parametrize("name", POLICY_OPTIONS)
def test_policy_option_composes_and_builds(make_session, name):
    session = make_session(f"policy={name}")
    policy = session.pipeline.policy
    assert isinstance(policy, Policy)
    own = shipped_yaml("policy", name)
    for key, value in own.items():
        if key != "defaults":
            got = getattr(policy.config, key)
            assert getattr(got, "value", got) == value, f"policy={name}: {key}"


def test_experiment_overrides_still_apply(make_session):
    session = make_session("+experiment=flipped_moth", "episode.trials=3", "policy.threshold=2.5")
    assert session.run.episode.trials == 3
    assert session.pipeline.policy.config.threshold == 2.5
    assert session.pipeline.plume_source.area.source_y < 0  # flipped: the source is mirrored


def test_defaults_compose(cache_dir):
    cfg = compose([f"cache_dir={cache_dir}"])
    assert cfg.policy.name == "moth" and cfg.plume_source.name == "windtunnel"
    assert cfg.task.name == "evaluate"


@pytest.mark.parametrize("override,words", [
    ("episode.trials=0", "episode.trials must be ≥ 1"),
    ("dt_s=0", "dt_s must be > 0"),
    ("policy.cast_side=0", "cast_side must be 1"),
    ("plume_source.n_frames=0", "n_frames must be ≥ 1"),
    ("sensors.chemical.noise_std=-1", "noise_std must be ≥ 0"),
    ("episode.start.x_range=[100,500]", "reach outside the map"),
])
def test_bad_values_raise_config_errors(cache_dir, override, words):
    with pytest.raises(ConfigError, match=words):
        compose([f"cache_dir={cache_dir}", override])
