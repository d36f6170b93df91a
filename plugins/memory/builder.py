"""``build_memory``: a run task that fills a memory of experiences from episodes.

    python -m oslkit task=build_memory encoder=scenario task.path=/tmp/mem episode.trials=20

The configured pipeline runs its episodes through the normal loop (policy ``moth`` by default,
on the ORIGINAL map only: a flipped plume is refused, so that flipped-map results test
generalisation, as in the paper). An observer records, at every step of every robot, the
scenario text of the run's encoder (``encoder=scenario``) and what the robot sensed. A teacher
then labels each scenario with the paper's actions (0: move against the wind, 1: move across
it) and a reasoning text:

* ``teacher=moth`` (default): the moth rule — surge (0) when the concentration exceeds
  ``threshold``, cast (1) otherwise — with templated reasoning, e.g. "The concentration 6.80
  is above the threshold 1.00, so the robot is inside the plume; moving against the wind leads
  toward the source. Response to user:#### 0";
* ``teacher=llm``: the moth rule's action, with the reasoning written by the run's
  ``llm_backend``. A reply that fails, or whose decoded action is not the rule's, falls back to
  the template (counted and logged).

Duplicate scenario texts are dropped (``dedup``), at most ``max_experiences`` are kept (a
seeded random subset), and they are embedded and stored in ``collection`` at ``path``
(default ``<run folder>/memory``) or on a server (``url``).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from collections import Counter
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
from omegaconf import OmegaConf

from oslkit import hookimpl
from oslkit_plugins.llm.templates import check_template
from oslkit.errors import ConfigError
from oslkit.progress import ProgressBar
from oslkit.recording import atomic_write_text
from oslkit.seeding import rng_for
from oslkit.tasks import Task
from oslkit.types import ChatRequest, Experience

from .embedders import make_embedder
from .errors import MemoryStoreError
from .store import MEMORY, MEMORY_DEPENDENCIES, MemoryStore, StoreConfig, StoreMode, open_store

__all__ = ["BuildMemoryConfig", "BuildMemoryTask", "IfExists", "StepCollector", "Teacher"]

log = logging.getLogger("oslkit.memory")

SURGE, CAST = 0, 1
ACTION_TEXT = {SURGE: "move against the wind direction", CAST: "move across the wind direction"}

IN_PLUME = ("The concentration {concentration:.2f} is above the threshold {threshold:.2f}, so "
            "the robot is inside the plume; moving against the wind leads toward the source. "
            "Response to user:#### {action}")
OUT_OF_PLUME = ("The concentration {concentration:.2f} is not above the threshold "
                "{threshold:.2f}, so the robot is outside the plume; moving across the wind "
                "searches for it. Response to user:#### {action}")
LLM_SYSTEM = (
    "You explain the decisions of a mobile robot that searches for an odor source in "
    "{environment}. At every step it takes one of two actions: 0 = move against the wind direction "
    "(surge upwind toward the source, used inside the odor plume), 1 = move across the wind "
    "direction (cast sideways to find the plume again). Reason briefly, step by step, from the "
    "numbers in the scenario, and end with the line 'Response to user:#### <action>'.")
LLM_PROMPT = ("{scenario}\nThe correct action here is {action} ({action_text}). Explain briefly "
              "why, then give the answer line.")


class Teacher(str, Enum):
    moth = "moth"
    llm = "llm"


class IfExists(str, Enum):
    error = "error"          # refuse to touch a collection that already holds experiences
    append = "append"        # add to it
    overwrite = "overwrite"  # replace what it holds


def _reasoning_fields() -> dict[str, Any]:
    return {"concentration": 1.0, "threshold": 1.0, "action": 0, "x": 1.0, "y": 1.0,
            "wind_speed_mps": 0.5, "wind_direction_deg": 0.0, "step": 0}


@dataclass
class BuildMemoryConfig(StoreConfig):
    """Where the memory goes (``path`` default: ``<run folder>/memory``) and how it is made."""

    #: who labels the scenarios: moth (the rule, templated reasoning) or llm (llm_backend)
    teacher: Teacher = Teacher.moth
    #: the moth rule's concentration threshold; null: the run's policy.threshold, else 1.0
    threshold: Optional[float] = None
    #: reasoning templates (str.format fields: concentration, threshold, action, x, y,
    #: wind_speed_mps, wind_direction_deg, step)
    reasoning_in_plume: str = IN_PLUME
    reasoning_out_of_plume: str = OUT_OF_PLUME
    #: keep at most this many experiences (a seeded random subset); 0 keeps all
    max_experiences: int = 0
    #: drop experiences whose scenario text was already seen
    dedup: bool = True
    #: when the collection already holds experiences: error, append or overwrite
    if_exists: IfExists = IfExists.error
    #: teacher=llm: the prompts (system field: environment, the plume source's description of
    #: the setup; user fields: scenario, action, action_text) and requests per batch
    llm_system_prompt: str = LLM_SYSTEM
    llm_prompt: str = LLM_PROMPT
    llm_batch_size: int = 16

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.path == MEMORY:
            raise ValueError("path=':memory:' would lose the memory at the end of the run; set "
                             "path=DIR (default: <run folder>/memory) or url=…")
        if self.max_experiences < 0:
            raise ValueError(f"max_experiences must be ≥ 0 (0 keeps all); got {self.max_experiences}")
        if self.llm_batch_size < 1:
            raise ValueError(f"llm_batch_size must be ≥ 1; got {self.llm_batch_size}")
        for key in ("reasoning_in_plume", "reasoning_out_of_plume"):
            check_template(key, getattr(self, key), _reasoning_fields())
        check_template("llm_system_prompt", self.llm_system_prompt, {"environment": ""})
        check_template("llm_prompt", self.llm_prompt,
                        {"scenario": "s", "action": 0, "action_text": "t"})


# ---------------------------------------------------------------------------- observing
@dataclass(frozen=True)
class Step:
    """What one robot sensed at one step, with its scenario text and the policy's action."""

    scenario: str
    trial: int
    step: int
    x: float
    y: float
    concentration: float
    wind_u: float
    wind_v: float
    policy_action: int


class StepCollector:
    """An observer: the scenario text and readings of every robot at every step."""

    def __init__(self, encoder: Any) -> None:
        self.encoder = encoder
        self.steps: list[Step] = []
        self._trial_ids = np.zeros(0, dtype=np.int64)

    @hookimpl
    def on_episode_start(self, trial_ids: Sequence[int], state: Any) -> None:
        self._trial_ids = np.asarray(trial_ids)

    @hookimpl
    def on_step_end(self, step: int, observation: Any, decision: Any, command: Any,
                    state: Any) -> None:
        texts = self.encoder.encode(observation).texts  # stateless: the text the policy saw
        if texts is None:
            raise ConfigError(f"task=build_memory records scenario texts, but encoder="
                              f"{self.encoder.name or type(self.encoder).__name__} produces "
                              f"none; add encoder=scenario")
        trials = self._trial_ids[observation.agent_ids].tolist()
        xy, c = observation.position.tolist(), observation.concentration.tolist()
        u, v = observation.wind_u.tolist(), observation.wind_v.tolist()
        actions = np.asarray(decision.actions).tolist()
        for b in range(observation.batch_size):
            self.steps.append(Step(texts[b], int(trials[b]), int(step), xy[b][0], xy[b][1],
                                   c[b], u[b], v[b], int(actions[b])))


# ---------------------------------------------------------------------------- teaching
def _fields(s: Step, threshold: float, action: int) -> dict[str, Any]:
    speed = math.hypot(s.wind_u, s.wind_v) if math.isfinite(s.wind_u + s.wind_v) else float("nan")
    direction = (math.degrees(math.atan2(s.wind_v, s.wind_u)) + 360.0) % 360.0 \
        if math.isfinite(speed) else float("nan")
    return {"concentration": s.concentration, "threshold": threshold, "action": action, "x": s.x,
            "y": s.y, "wind_speed_mps": speed, "wind_direction_deg": direction, "step": s.step}


def moth_label(s: Step, threshold: float, config: BuildMemoryConfig) -> tuple[int, str]:
    """(action, templated reasoning) of the moth rule: surge above the threshold, else cast."""
    action = SURGE if s.concentration > threshold else CAST
    template = config.reasoning_in_plume if action == SURGE else config.reasoning_out_of_plume
    return action, template.format_map(_fields(s, threshold, action))


def llm_reasonings(backend: Any, steps: Sequence[Step], actions: Sequence[int],
                   fallbacks: Sequence[str], config: BuildMemoryConfig,
                   environment: str = "a wind tunnel") -> tuple[list[str], list[str]]:
    """Reasoning texts written by ``backend`` for (scenario, action) pairs, in batches.

    Returns (reasonings, sources): the source is ``"llm"``, or ``"template"`` where the call
    failed or the reply's decoded action is not the rule's (then ``fallbacks[i]`` is used).
    """
    from oslkit_plugins.llm.decoder import decode_action

    out, sources = [], []
    system = config.llm_system_prompt.format_map({"environment": environment})
    answer = "Response to user:#### {}"
    for lo in range(0, len(steps), config.llm_batch_size):
        chunk = range(lo, min(len(steps), lo + config.llm_batch_size))
        requests = [ChatRequest(messages=[
            {"role": "system", "content": system},
            {"role": "user", "content": config.llm_prompt.format_map(
                {"scenario": steps[i].scenario, "action": actions[i],
                 "action_text": ACTION_TEXT[actions[i]]})}]) for i in chunk]
        replies = backend.complete(requests)
        for i, reply in zip(chunk, replies):
            decoded = None if reply.error else decode_action(reply.text, (SURGE, CAST)).action
            if decoded != actions[i]:
                why = reply.error or (f"decoded action {decoded}" if decoded is not None
                                      else "no action found")
                log.warning("teacher llm: reply for trial %d step %d not used (%s; expected "
                            "%d), templated reasoning instead; raw reply: %r", steps[i].trial,
                            steps[i].step, why, actions[i], (reply.text or "")[:500])
                out.append(fallbacks[i])
                sources.append("template")
                continue
            text = reply.text.strip()
            if "####" not in text:  # keep the paper's answer line in every stored reasoning
                text += "\n" + answer.format(actions[i])
            out.append(text)
            sources.append("llm")
        log.info("teacher llm: %d of %d reasoning texts", min(len(steps), lo + len(chunk)),
                 len(steps))
    return out, sources


def select(steps: list[Step], *, dedup: bool, limit: int,
           rng: np.random.Generator) -> tuple[list[Step], int]:
    """(kept steps, duplicates dropped): first occurrences of each scenario text, then a
    random subset of at most ``limit`` (0: all), in their original order."""
    dropped = 0
    if dedup:
        seen: set[str] = set()
        unique = []
        for s in steps:
            if s.scenario in seen:
                dropped += 1
                continue
            seen.add(s.scenario)
            unique.append(s)
        steps = unique
    if limit and len(steps) > limit:
        keep = np.sort(rng.choice(len(steps), size=limit, replace=False))
        steps = [steps[i] for i in keep]
    return steps, dropped


def _chosen(session: Any, group: str) -> str:
    """The option chosen for ``group`` (``plume_source: arena``, ``policy: moth_alternate``:
    Hydra's choice where the run came from the command line, which says more than the
    component's name, ``filament`` or ``moth``), else the component's name."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            choice = HydraConfig.get().runtime.choices.get(group)
            if choice:
                return str(choice)
    except Exception:  # no Hydra run (the Python API): the component's name says enough
        pass
    return str(getattr(session.pipeline, group).name)


# ---------------------------------------------------------------------------- the task
class BuildMemoryTask(Task):
    """Runs the configured episodes and stores the labelled scenarios as experiences."""

    Config = BuildMemoryConfig
    dependencies = MEMORY_DEPENDENCIES

    def run(self, session: Any) -> int:
        config: BuildMemoryConfig = self.config
        self._refuse_flipped(session)
        store_config = self._store_config(session)
        embedder = make_embedder(config.embedder, config.embedder_options)
        embedder.check_available()
        pipeline = session.pipeline
        if config.teacher == Teacher.llm and pipeline.llm_backend is not None \
                and pipeline.llm_backend.name == "none":
            raise ConfigError("task.teacher=llm writes the reasoning with the run's language "
                              "model, but llm_backend=none; choose one (llm_backend=…), or use "
                              "task.teacher=moth")
        if pipeline.encoder is None or pipeline.encoder.name == "none":
            # the memory holds scenario texts: without an encoder that writes them, the build
            # would run every episode and store nothing
            raise ConfigError("task=build_memory stores the scenario texts an encoder writes, "
                              "but encoder=none; set encoder=scenario (as "
                              "+experiment=build_memory does)")
        threshold = self._threshold(pipeline.policy)
        # Open the memory first: a locked folder or an embedder mismatch is reported before
        # the episodes run, not after.
        store = open_store(store_config, embedder=embedder, create_if_missing=True)
        try:
            existing = store.count()
            if existing and config.if_exists == IfExists.error:
                raise MemoryStoreError(
                    f"the collection {store.collection!r} in {store.where} already holds "
                    f"{existing} experiences; set task.if_exists=append to add to them or "
                    f"task.if_exists=overwrite to replace them")
            collector = StepCollector(pipeline.encoder)
            run = session.run
            spec = session.episode_spec()
            batches = math.ceil(run.episode.trials / (run.episode.batch_size or run.episode.trials))
            observers = [collector, ProgressBar(spec.max_steps * batches, run.episode.trials,
                                                enabled=run.output.progress)]
            log.info("build_memory: %d episodes of policy %s on %s (%s); teacher %s, threshold "
                     "%g", run.episode.trials, pipeline.policy.name, pipeline.plume_source.name,
                     pipeline.world.area.describe(), config.teacher.value, threshold)
            for obs in observers:
                session.pm.register(obs)
            try:
                results = session.run_trials()
            except KeyboardInterrupt:
                log.warning("interrupted: nothing was stored in %s", store.where)
                return 130
            finally:
                for obs in observers:
                    session.pm.unregister(obs)
            summary = self._store(session, store, collector.steps, threshold, existing)
            summary["episodes"] = len(results)
            summary["episodes_found_source"] = sum(r.success for r in results)
        finally:
            store.close()
        if session.run_dir is not None:
            atomic_write_text(session.run_dir / "config.yaml",
                              OmegaConf.to_yaml(session.cfg, resolve=True))
            atomic_write_text(session.run_dir / "memory_summary.json",
                              json.dumps(summary, indent=2) + "\n")
        return 0

    # -------------------------------------------------------------- steps
    def _refuse_flipped(self, session: Any) -> None:
        plume = session.cfg.get("plume_source") or {}
        if bool(plume.get("flip", False)):
            raise ConfigError(
                "task=build_memory builds memories on the original map only, and "
                "plume_source.flip=true is the flipped map: in the paper's setup the memory "
                "comes from the original map so that results on the flipped map test "
                "generalisation. Set plume_source.flip=false (or drop +experiment=flipped_*)")

    def _store_config(self, session: Any) -> StoreConfig:
        config: BuildMemoryConfig = self.config
        if config.mode != StoreMode.memory:
            return config
        if session.run_dir is None:
            raise ConfigError("task=build_memory needs task.path=DIR (or task.url=…) when there "
                              "is no run folder to put the memory in")
        return dataclasses.replace(config, path=str(Path(session.run_dir) / "memory"))

    def _threshold(self, policy: Any) -> float:
        if self.config.threshold is not None:
            return float(self.config.threshold)
        value = getattr(getattr(policy, "config", None), "threshold", None)
        return float(value) if isinstance(value, (int, float)) else 1.0

    def _store(self, session: Any, store: MemoryStore, steps: list[Step], threshold: float,
               existing: int) -> dict[str, Any]:
        config: BuildMemoryConfig = self.config
        rng = rng_for(session.run.seed, "task.build_memory")
        kept, duplicates = select(steps, dedup=config.dedup, limit=config.max_experiences, rng=rng)
        labels = [moth_label(s, threshold, config) for s in kept]
        actions = [a for a, _ in labels]
        reasonings = [r for _, r in labels]
        sources = ["template"] * len(kept)
        if config.teacher == Teacher.llm and kept:
            reasonings, sources = llm_reasonings(session.pipeline.llm_backend, kept, actions,
                                                 reasonings, config,
                                                 session.pipeline.world.environment)
        plume, teacher_policy = _chosen(session, "plume_source"), _chosen(session, "policy")
        episodes = session.run.episode.trials
        experiences = [
            Experience(scenario=s.scenario, reasoning=r, action=a, metadata={
                "trial": s.trial, "step": s.step, "x": s.x, "y": s.y,
                "concentration": s.concentration, "wind_u": s.wind_u, "wind_v": s.wind_v,
                "threshold": threshold, "policy_action": s.policy_action,
                "teacher": config.teacher.value, "reasoning_source": src,
                "experiment": session.run.experiment, "plume_source": plume,
                "policy": teacher_policy, "episodes": episodes})
            for s, a, r, src in zip(kept, actions, reasonings, sources)]
        if existing and config.if_exists == IfExists.overwrite:
            store.clear()
            log.info("removed the %d experiences %s held", existing, store.where)
        store.add(experiences)
        counts = Counter(actions)
        summary = {
            "where": store.where, "collection": store.collection,
            "embedder": store.embedder.name, "embedder_options": store.embedder.options(),
            "dim": store.layout.dim, "steps_seen": len(steps), "duplicates_dropped": duplicates,
            "stored": len(experiences), "total_in_collection": store.count(),
            "actions": {str(a): counts.get(a, 0) for a in (SURGE, CAST)},
            "teacher": config.teacher.value, "threshold": threshold,
            "llm_fallbacks": sum(1 for s in sources if s == "template")
            if config.teacher == Teacher.llm else 0,
        }
        log.info("stored %d experiences (%d surge, %d cast; %d steps seen, %d duplicates "
                 "dropped) in collection %r in %s, embedded with %s", len(experiences),
                 counts.get(SURGE, 0), counts.get(CAST, 0), len(steps), duplicates,
                 store.collection, store.where, store.embedder.describe())
        return summary
