"""``task=build_memory``: experiences from short episodes on the original map, labelled by the
moth rule (or an LLM), stored on disk; the flipped map and a text-less encoder are refused."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Sequence

import pytest

from oslkit import hookimpl
from oslkit.app import compose
from oslkit.config import component_config
from oslkit.errors import ConfigError
from oslkit.interfaces import LLMBackend
from oslkit.plugins import make_plugin_manager
from oslkit.session import Session
from oslkit.types import ChatRequest, Completion
from oslkit_plugins.memory import MemoryStoreError, StoreConfig, open_store

SHORT = ["task=build_memory", "encoder=scenario", "episode.trials=3", "episode.time_limit_s=40",
         # starts on the plume's centreline and beside it, so both actions occur
         "episode.start.mode=fixed", "episode.start.positions=[[120,12],[150,60],[90,-30]]"]


def run_task(session: Session) -> int:
    cls, config = component_config(session.cfg.task, "task", "task", session.registry)
    return cls(config).run(session)


def stored(path, embedder="hashing", **options):
    with open_store(StoreConfig(path=str(path), embedder=embedder, embedder_options=options),
                    create_if_missing=False) as store:
        return [exp for _, exp, _ in store.points()]


def test_moth_teacher_labels_every_step_by_the_rule(make_session, tmp_path):
    mem, run_dir = tmp_path / "mem", tmp_path / "run"
    run_dir.mkdir()
    session = make_session(*SHORT, f"task.path={mem}", "task.embedder=hashing",
                           "policy.threshold=2.0", run_dir=run_dir)
    assert run_task(session) == 0
    exps = stored(mem)
    summary = json.loads((run_dir / "memory_summary.json").read_text())
    assert summary["stored"] == len(exps) == summary["steps_seen"] > 0
    assert summary["threshold"] == 2.0  # taken from the run's moth policy
    actions = set()
    for e in exps:
        c = e.metadata["concentration"]
        assert e.action == (0 if c > 2.0 else 1), e
        assert e.metadata["threshold"] == 2.0 and e.metadata["teacher"] == "moth"
        assert f"{c:.2f}" in e.scenario and e.scenario.startswith(f"Frame {e.metadata['step']}:")
        assert e.reasoning.endswith(f"Response to user:#### {e.action}")
        assert ("is above the threshold 2.00" in e.reasoning) == (e.action == 0)
        assert e.action == e.metadata["policy_action"]  # the moth policy drove the episodes
        actions.add(e.action)
    assert actions == {0, 1}
    assert sorted(summary["actions"].values()) == sorted(
        [sum(e.action == 0 for e in exps), sum(e.action == 1 for e in exps)])


def test_the_flipped_map_is_refused(make_session, tmp_path):
    session = make_session(*SHORT, f"task.path={tmp_path / 'mem'}", "task.embedder=hashing",
                           "plume_source.flip=true")
    with pytest.raises(ConfigError, match="original map only.*flip"):
        run_task(session)
    assert not (tmp_path / "mem").exists()  # refused before anything was opened


def test_an_encoder_without_texts_is_refused(make_session, tmp_path):
    overrides = [o for o in SHORT if o != "encoder=scenario"]
    session = make_session(*overrides, f"task.path={tmp_path / 'mem'}", "task.embedder=hashing")
    with pytest.raises(ConfigError, match="set encoder=scenario"):
        run_task(session)
    assert not (tmp_path / "mem").exists()  # refused before an empty memory was made


def test_an_existing_collection_needs_append_or_overwrite(make_session, tmp_path):
    mem = tmp_path / "mem"
    base = [*SHORT, f"task.path={mem}", "task.embedder=hashing"]
    assert run_task(make_session(*base)) == 0
    first = len(stored(mem))
    with pytest.raises(MemoryStoreError, match=f"already holds {first} experiences"):
        run_task(make_session(*base))
    # other start positions give other experiences: appended to the first ones
    other = [*base, "episode.start.positions=[[170,12]]", "episode.trials=1"]
    assert run_task(make_session(*other, "task.if_exists=append")) == 0
    appended = len(stored(mem))
    assert appended > first
    assert run_task(make_session(*other, "task.if_exists=overwrite")) == 0
    assert len(stored(mem)) == appended - first


def test_dedup_and_max_experiences(make_session, tmp_path):
    coarse = "encoder.template='The odor concentration at the robot is {concentration:.0f}.'"
    session = make_session(*SHORT, coarse, f"task.path={tmp_path / 'a'}", "task.embedder=hashing",
                           run_dir=tmp_path)
    assert run_task(session) == 0
    exps = stored(tmp_path / "a")
    summary = json.loads((tmp_path / "memory_summary.json").read_text())
    texts = [e.scenario for e in exps]
    assert len(set(texts)) == len(texts) and summary["duplicates_dropped"] > 0
    assert summary["steps_seen"] == len(exps) + summary["duplicates_dropped"]
    session = make_session(*SHORT, f"task.path={tmp_path / 'b'}", "task.embedder=hashing",
                           "task.max_experiences=7")
    assert run_task(session) == 0
    assert len(stored(tmp_path / "b")) == 7


def test_the_default_path_is_in_the_run_folder_and_minilm_embeds(make_session, tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    session = make_session(*SHORT, "episode.trials=1", "episode.time_limit_s=8", run_dir=run_dir)
    assert run_task(session) == 0
    with open_store(StoreConfig(path=str(run_dir / "memory")), create_if_missing=False) as store:
        assert store.layout.embedder == "minilm" and store.layout.dim == 384
        assert 0 < store.count() <= 8


# ---------------------------------------------------------------------------- teacher=llm
@dataclass
class TeacherBackendConfig:
    #: answer with the wrong action for scenarios of this frame
    wrong_frame: int = 0


class TeacherBackend(LLMBackend):
    """Explains the action it is told, except at ``wrong_frame``, where it contradicts it."""

    Config = TeacherBackendConfig

    async def acomplete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        out = []
        for r in requests:
            user = r.messages[-1]["content"]
            action = int(re.search(r"correct action here is (\d)", user).group(1))
            frame = int(re.search(r"Frame (\d+):", user).group(1))
            if frame == self.config.wrong_frame:
                action = 1 - action
            out.append(Completion(text=f"LLM: step by step, action {action} fits. "
                                       f"Response to user:#### {action}"))
        return out


class TeacherPlugin:
    __name__ = "memory_test_teacher"

    @hookimpl
    def register_llm_backends(self, register):
        register("memory_test_teacher", TeacherBackend)


def test_llm_teacher_writes_the_reasoning_and_falls_back_when_it_contradicts(cache_dir, tmp_path):
    pm = make_plugin_manager(plugins=[TeacherPlugin()])
    cfg = compose([f"cache_dir={cache_dir}", "output.progress=false", *SHORT,
                   "llm_backend=memory_test_teacher", "task.teacher=llm",
                   f"task.path={tmp_path / 'mem'}", "task.embedder=hashing",
                   "task.llm_batch_size=4"], pm=pm)
    with Session(cfg, run_dir=tmp_path, pm=pm) as session:
        assert run_task(session) == 0
    exps = stored(tmp_path / "mem")
    summary = json.loads((tmp_path / "memory_summary.json").read_text())
    at_zero = [e for e in exps if e.metadata["step"] == 0]
    assert len(at_zero) == 3 and summary["llm_fallbacks"] == 3
    for e in exps:
        c = e.metadata["concentration"]
        assert e.action == (0 if c > 1.0 else 1)  # the rule's action, whatever the LLM said
        if e.metadata["step"] == 0:
            assert e.metadata["reasoning_source"] == "template"
            assert e.reasoning.startswith("The concentration")
        else:
            assert e.metadata["reasoning_source"] == "llm"
            assert e.reasoning == (f"LLM: step by step, action {e.action} fits. "
                                   f"Response to user:#### {e.action}")


def test_llm_teacher_without_a_language_model_is_refused(make_session, tmp_path):
    session = make_session(*SHORT, "task.teacher=llm", f"task.path={tmp_path / 'mem'}",
                           "task.embedder=hashing")
    with pytest.raises(ConfigError, match="llm_backend=none"):
        run_task(session)


def test_the_documented_command_builds_a_memory_the_tools_read(run_cli, tmp_path):
    mem = tmp_path / "mem"
    status, out, err = run_cli("task=build_memory", "encoder=scenario", f"task.path={mem}",
                               "task.embedder=hashing", "episode.trials=2",
                               "episode.time_limit_s=20", "output.progress=false")
    assert status == 0, err
    status, out, err = run_cli("memory", "info", str(mem), cache=False)
    assert status == 0, err
    count = int(re.search(r"experiences: (\d+)", out).group(1))
    assert 0 < count <= 40
    status, out, err = run_cli("task=build_memory", "encoder=scenario", f"task.path={mem}",
                               "task.embedder=hashing", "plume_source.flip=true",
                               "output.progress=false")
    assert status == 2 and "original map only" in out + err and "Traceback" not in out + err


def test_the_build_memory_experiment_composes_the_paper_setup(tmp_path):
    cfg = compose(["+experiment=build_memory", f"task.path={tmp_path}"])
    assert cfg.task.name == "build_memory" and cfg.encoder.name == "scenario"
    assert cfg.policy.name == "moth" and cfg.plume_source.flip is False
    assert cfg.task.max_experiences == 2000


def test_llm_teacher_prompt_names_the_setup_of_the_plume_source(make_session):
    from oslkit_plugins.memory.builder import BuildMemoryConfig, Step, llm_reasonings

    class Recorder:
        def __init__(self):
            self.systems = []

        def complete(self, requests):
            self.systems += [r.messages[0]["content"] for r in requests]
            return [Completion(text="Response to user:#### 1") for _ in requests]

    arena = make_session("+setup=arena").pipeline.plume_source
    step = Step(trial=0, step=3, scenario="Frame 3: …", x=1.0, y=2.0, concentration=0.0,
                wind_u=0.6, wind_v=0.0, policy_action=1)
    systems = {}
    for where, environment in (("arena", arena.environment), ("tunnel", "a wind tunnel")):
        backend = Recorder()
        llm_reasonings(backend, [step], [1], ["template"], BuildMemoryConfig(path="unused"),
                       environment)
        systems[where] = backend.systems[0]
    assert "wind tunnel" not in systems["arena"] and "indoor arena" in systems["arena"]
    assert "searches for an odor source in a wind tunnel." in systems["tunnel"]
    with pytest.raises(ValueError, match="llm_system_prompt"):
        BuildMemoryConfig(path="unused", llm_system_prompt="in {place}")
