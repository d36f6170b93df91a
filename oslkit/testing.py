"""Executable contracts: ``check_<kind>(component)`` for plugin authors and our own tests.

Like Gymnasium's ``check_env``: call the check on a built component and it raises
:class:`AssertionError` with a sentence naming the broken rule. :func:`check_registered` builds
every installed component with its default config and checks it::

    from oslkit.testing import check_registered
    check_registered()              # all kinds, all installed plugins
    check_registered("policy")      # just the policies
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any, Iterable

import numpy as np
from omegaconf import OmegaConf

from .config import schema_for
from .errors import ConfigError
from .interfaces import (Actuator, Encoder, LLMBackend, Platform, Policy, PlumeSource,
                         Retriever, Sensor, World)
from .kinds import component_kinds
from .types import (ChatRequest, Command, Completion, Decision, Encoded, Observation, Retrieved,
                    RobotState, SearchArea)

__all__ = [
    "CheckedComponents", "check_actuator", "check_component", "check_encoder",
    "check_llm_backend", "check_platform", "check_plume_source", "check_policy",
    "check_registered", "check_retriever", "check_sensor", "check_world", "contract_node",
    "make_observation", "random_positions"]

log = logging.getLogger(__name__)


def _ensure(ok: Any, message: str) -> None:
    if not ok:
        raise AssertionError(message)


def random_positions(area: SearchArea, n: int, seed: int = 0) -> np.ndarray:
    """n positions (n, 2) drawn uniformly inside ``area``."""
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(area.x_min, area.x_max, n),
                     rng.uniform(area.y_min, area.y_max, n)], axis=1)


def make_observation(n: int = 4, *, area: SearchArea | None = None, seed: int = 0,
                     concentration: np.ndarray | None = None, step: int = 0) -> Observation:
    """A plausible Observation batch for checking encoders and policies."""
    area = area or SearchArea(0, 200, -110, 110, 2, 12)
    rng = np.random.default_rng(seed)
    pos = random_positions(area, n, seed)
    c = rng.uniform(0, 5, n) if concentration is None else np.asarray(concentration, float)
    u, v = rng.uniform(0.2, 1.0, n), rng.normal(0, 0.2, n)
    channels = {"concentration": c, "concentration_norm": np.clip(c / 5, 0, 1), "wind_u": u,
                "wind_v": v}
    return Observation(step=step, time_s=float(step), agent_ids=np.arange(n), position=pos,
                       heading_rad=np.full(n, np.pi), concentration=c,
                       concentration_norm=channels["concentration_norm"], wind_u=u, wind_v=v,
                       channels=channels)


# ---------------------------------------------------------------------------- per kind
def check_plume_source(plume: PlumeSource, n: int = 16) -> None:
    """Shapes, finiteness, determinism per step, batch size 1, a sane area, and the setup in
    words."""
    try:
        a = plume.area
    except ConfigError:
        return  # the `none` plume source: reading it is a configuration mistake, reported as such
    name = type(plume).__name__
    _ensure(a.x_min < a.x_max and a.y_min < a.y_max, f"{name}.area is empty: {a}")
    _ensure(a.contains(a.source[None])[0], f"{name}: the source {a.source} lies outside its area")
    _ensure(a.unit_m > 0, f"{name}.area.unit_m must be > 0")
    _ensure(isinstance(plume.environment, str) and plume.environment.strip() != "",
            f"{name}.environment must describe the setup in words (e.g. 'a wind tunnel')")
    xy = random_positions(a, n)
    for step in (0, 1, 7):
        c = plume.concentration(xy, step)
        _ensure(np.shape(c) == (n,), f"{name}.concentration must return ({n},), got {np.shape(c)}")
        _ensure(np.all(np.isfinite(c)) and np.all(c >= 0), f"{name}.concentration must be finite, ≥ 0")
        _ensure(np.array_equal(c, plume.concentration(xy, step)),
                f"{name}.concentration is not deterministic for a step")
        nb = plume.neighborhood(xy, step)
        _ensure(np.shape(nb) == (n, 3, 3), f"{name}.neighborhood must return ({n}, 3, 3)")
        _ensure(np.allclose(nb[:, 1, 1], c), f"{name}.neighborhood[:, 1, 1] must equal concentration")
        w = plume.wind(xy, step)
        _ensure(np.shape(w) == (n, 2), f"{name}.wind must return ({n}, 2), got {np.shape(w)}")
        _ensure(np.all(np.isfinite(w)), f"{name}.wind must be finite everywhere in the area")
    _ensure(np.shape(plume.concentration(xy[:1], 0)) == (1,), f"{name}: batch size 1 fails")
    _ensure(plume.concentration_scale > 0, f"{name}.concentration_scale must be > 0")
    x, y, field = plume.concentration_map(0)
    _ensure(np.shape(field) == (len(y), len(x)), f"{name}.concentration_map: field must be (ny, nx)")


def check_world(world: World) -> None:
    """A sane area with the source inside, units, a description, and a drawable background."""
    a = world.area
    name = type(world).__name__
    _ensure(isinstance(a, SearchArea), f"{name}.area must be a SearchArea")
    _ensure(a.x_min < a.x_max and a.y_min < a.y_max, f"{name}.area is empty: {a}")
    _ensure(a.contains(a.source[None])[0], f"{name}: the source {a.source} lies outside its area")
    _ensure(a.unit_m > 0, f"{name}.area.unit_m must be > 0")
    _ensure(isinstance(world.environment, str) and world.environment.strip() != "",
            f"{name}.environment must describe the setup in words")
    background = world.background()
    if background is not None:
        x, y, c = background
        _ensure(np.shape(c) == (len(y), len(x)), f"{name}.background: c must be (ny, nx)")


def check_platform(platform: Platform) -> None:
    """Connects and disconnects (twice, harmlessly), and its clock starts at 0 and advances."""
    name = type(platform).__name__
    with platform:
        times = [platform.time_s(k) for k in range(4)]
        _ensure(times[0] == 0.0, f"{name}.time_s(0) must be 0 (the episode's start)")
        _ensure(all(b > a for a, b in zip(times, times[1:])), f"{name}.time_s must increase")
        if not platform.paced:
            platform.wait_for_step(1)  # must return at once
    platform.disconnect()  # a second disconnect must be harmless


def check_sensor(sensor: Sensor, area: SearchArea, n: int = 8) -> None:
    """Declared channels come back with a leading batch axis, for subsets and batch size 1."""
    name = type(sensor).__name__
    _ensure(len(type(sensor).channels) > 0, f"{name}.channels must name what read() returns")
    for batch in (n, 1):
        sensor.reset(batch)
        state = RobotState(random_positions(area, batch), np.zeros(batch))
        out = sensor.read(state, 0, np.arange(batch))
        _ensure(set(type(sensor).channels) <= set(out),
                f"{name}.read returned {sorted(out)}, missing {sorted(set(sensor.channels) - set(out))}")
        for ch, value in out.items():
            _ensure(np.shape(value)[:1] == (batch,), f"{name}: channel {ch!r} has shape "
                                                     f"{np.shape(value)}, expected ({batch}, …)")


def check_encoder(encoder: Encoder, n: int = 4) -> None:
    obs = make_observation(n)
    enc = encoder.encode(obs)
    name = type(encoder).__name__
    _ensure(isinstance(enc, Encoded), f"{name}.encode must return Encoded")
    if enc.texts is not None:
        _ensure(len(enc.texts) == n and all(isinstance(t, str) for t in enc.texts),
                f"{name}: texts must be {n} strings")
    if enc.features is not None:
        _ensure(np.shape(enc.features)[0] == n, f"{name}: features need a leading batch axis")


def check_retriever(retriever: Retriever, n: int = 3) -> None:
    name = type(retriever).__name__
    enc = Encoded(texts=[f"scenario {i}" for i in range(n)])
    out = retriever.retrieve(enc)
    _ensure(isinstance(out, Retrieved), f"{name}.retrieve must return Retrieved")
    _ensure(len(out.experiences) == n and len(out.scores) == n,
            f"{name}: one list of experiences and scores per robot")
    for exps, scores in zip(out.experiences, out.scores):
        _ensure(len(exps) == len(scores), f"{name}: one score per experience")
        _ensure(list(scores) == sorted(scores, reverse=True), f"{name}: best first")
    empty = retriever.retrieve(enc, k=0)
    _ensure(all(len(e) == 0 for e in empty.experiences), f"{name}: k=0 must retrieve nothing")


def check_llm_backend(backend: LLMBackend, n: int = 2) -> None:
    """A batch in, one Completion per request out, in order; failures as Completion.error."""
    name = type(backend).__name__
    reqs = [ChatRequest(messages=[{"role": "user", "content": f"Say {i}."}]) for i in range(n)]
    try:
        out = asyncio.run(backend.acomplete(reqs))
    except ConfigError:
        return  # the `none` backend: using it is a configuration mistake, reported as such
    _ensure(isinstance(out, list) and len(out) == n, f"{name}.acomplete must return {n} results")
    _ensure(all(isinstance(c, Completion) for c in out), f"{name}: results must be Completion")


def check_policy(policy: Policy, n: int = 6, encoder: Encoder | None = None) -> None:
    """Actions (B,) are integers of the declared action set, for full batches, subsets and B = 1.
    ``encoder`` encodes the observations for policies that read texts (else ``Encoded()``)."""
    name = type(policy).__name__
    encode = encoder.encode if encoder is not None else (lambda obs: Encoded())
    for batch in (n, 1):
        policy.reset(batch)
        obs = make_observation(batch, concentration=np.linspace(0, 8, batch))
        for step in range(3):
            d = policy.decide(obs, encode(obs), Retrieved.empty(batch))
            _ensure(isinstance(d, Decision), f"{name}.decide must return Decision")
            a = np.asarray(d.actions)
            _ensure(a.shape == (batch,) and a.dtype.kind in "iu",
                    f"{name}: actions must be ({batch},) integers, got {a.shape} {a.dtype}")
            _ensure(np.all((a >= 0) & (a < d.action_set.n)),
                    f"{name}: actions {a} outside the action set {d.action_set.labels}")
    policy.reset(n)
    sub = make_observation(n)
    half = np.arange(0, n, 2)
    part = Observation(step=1, time_s=1.0, agent_ids=half, position=sub.position[half],
                       heading_rad=sub.heading_rad[half], concentration=sub.concentration[half],
                       concentration_norm=sub.concentration_norm[half], wind_u=sub.wind_u[half],
                       wind_v=sub.wind_v[half])
    d = policy.decide(part, encode(part), Retrieved.empty(len(half)))
    _ensure(np.shape(d.actions) == (len(half),), f"{name}: a subset of agent_ids must work")


def check_actuator(actuator: Actuator, area: SearchArea, n: int = 5) -> None:
    """Zero speed stays put, only the commanded robots move, earlier states are not modified."""
    name = type(actuator).__name__
    start = random_positions(area, n)
    s0 = actuator.reset(start, np.zeros(n))
    _ensure(np.shape(s0.position) == (n, 2) and np.shape(s0.heading_rad) == (n,),
            f"{name}.reset must return the batch state")
    before = s0.position.copy()
    s1 = actuator.apply(Command(np.zeros(n), np.zeros(n)), np.arange(n))
    _ensure(np.allclose(s1.position, start), f"{name}: zero speed must not move the robots")
    ids = np.array([0])
    s2 = actuator.apply(Command(np.zeros(1), np.full(1, 0.05)), ids)
    _ensure(not np.allclose(s2.position[0], start[0]), f"{name}: a commanded robot must move")
    _ensure(np.allclose(s2.position[1:], start[1:]), f"{name}: robots not in agent_ids must stay")
    _ensure(np.array_equal(s0.position, before), f"{name}: apply() modified an earlier state")


# ---------------------------------------------------------------------------- everything
def contract_node(kind: str, name: str, cls: type, workdir: Any) -> Any:
    """The config a contract check builds ``cls`` with: its defaults, merged with what the
    class's optional ``contract_example(workdir)`` classmethod returns. A component that cannot
    work without user input (a data file's path) provides that method, writing any example
    input it needs under ``workdir``."""
    node = OmegaConf.structured(schema_for(kind, name, cls))
    example = getattr(cls, "contract_example", None)
    if example is not None:
        from pathlib import Path

        folder = Path(workdir) / "contract" / f"{kind}.{name}"
        folder.mkdir(parents=True, exist_ok=True)
        node = OmegaConf.merge(node, example(folder))
    return node


def check_component(session: Any, kind: str, name: str) -> None:
    """Build the registered component ``kind:name`` in ``session`` with its contract config
    (defaults, plus its ``contract_example``), together with the components its
    ``contract_slots`` name, and run the kind's contract check on it."""
    registry = session.registry
    reg = registry.get(kind, name)
    area = session.build("world").area  # sensors and actuators are checked on the run's map
    # Components that need others (an LLM policy needs an encoder and a backend) name the
    # options to be checked with in ``contract_slots``: slot → option.
    deps = dict(getattr(reg.cls, "contract_slots", {}) or {})
    saved = {slot: session._components.get(slot) for slot in deps}
    try:
        for slot, option in deps.items():
            dep = registry.get(slot, option)
            session._components[slot] = session.build(
                f"contract.{slot}.{option}", slot,
                contract_node(slot, option, dep.cls, session.cache_dir))
        node = contract_node(kind, name, reg.cls, session.cache_dir)
        component = session.build(f"contract.{kind}.{name}", kind, node)
        # the kinds table names each kind's check; sensors and actuators also get the area,
        # a policy the encoder it was built with
        check = globals()[next(k.check for k in component_kinds() if k.name == kind)]
        extra: dict[str, Any] = {"sensor": {"area": area}, "actuator": {"area": area},
                                 "policy": {"encoder": session._components.get("encoder")
                                            if "encoder" in deps else None}}.get(kind, {})
        try:
            check(component, **extra)
        except AssertionError as exc:
            raise AssertionError(f"{kind} {name!r} ({reg.origin}): {exc}") from exc
        finally:
            component.close()
    finally:
        for slot, previous in saved.items():
            if previous is None:
                session._components.pop(slot, None)
            else:
                session._components[slot] = previous


#: the kinds with a contract check, from the kinds table
PIPELINE_KINDS = tuple(k.name for k in component_kinds() if k.check)


class CheckedComponents(list):
    """The ``kind:name`` of every component :func:`check_registered` checked (a list), and in
    :attr:`skipped` those it could not build because an optional library is missing
    (``kind:name`` → the one-line reason, naming the extra to install)."""

    def __init__(self) -> None:
        super().__init__()
        self.skipped: dict[str, str] = {}


def check_registered(kinds: Iterable[str] | str | None = None, *,
                     session: Any = None) -> CheckedComponents:
    """Run :func:`check_component` on every registered component of ``kinds`` (default: all).

    Returns the ``kind:name`` list checked. A component whose optional dependency is not
    installed (:class:`oslkit.extras.MissingDependencyError`: ``policy=dqn`` without torch on a
    core-only install) is skipped, logged with the extra that brings it and listed in the
    result's ``skipped``; every other failure is raised."""
    from .app import compose
    from .extras import MissingDependencyError
    from .session import Session

    if isinstance(kinds, str):
        kinds = [kinds]
    own = session is None
    session = session or Session(compose(["output.progress=false"]))
    checked = CheckedComponents()
    try:
        for kind in (list(kinds) if kinds is not None else PIPELINE_KINDS):
            for reg in session.registry.entries(kind):
                try:
                    check_component(session, kind, reg.name)
                except MissingDependencyError as exc:
                    checked.skipped[f"{kind}:{reg.name}"] = str(exc)
                    log.warning("skipped %s %r: %s", kind, reg.name, exc)
                    continue
                checked.append(f"{kind}:{reg.name}")
    finally:
        if own:
            session.close()
    return checked
