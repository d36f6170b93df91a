"""The kinds table is the one place kinds are declared; every hook is documented and exercised.

These meta-tests hold the rest of the code to the table: a registration hookspec per kind, the
default run choosing each kind's default, the schemas, slots, pipeline and contract checks all
derived from it — and every hookspec documented, and called in a run by a plugin that
implements them all (a new hookspec that nothing calls fails here).
"""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from oslkit import hookimpl, hookspecs, testing
from oslkit.config import RunConfig
from oslkit.kinds import KINDS, Role, component_kinds
from oslkit.loop import Pipeline
from oslkit.registry import REGISTRABLE_KINDS, Registry, hook_name

HOOKSPECS = {name: fn for name, fn in vars(hookspecs).items()
             if callable(fn) and hasattr(fn, "oslkit_spec")}


def test_every_kind_has_a_documented_registration_hook():
    for row in KINDS:
        assert row.hook in HOOKSPECS, f"no hookspec {row.hook} for kind {row.name}"
        assert row.hook == hook_name(row.name)
        assert REGISTRABLE_KINDS[row.name] is row.interface


def test_the_default_run_chooses_each_kinds_default():
    conf = OmegaConf.load(Path(hookspecs.__file__).parent.parent / "conf" / "config.yaml")
    chosen: dict[str, list[str]] = {}
    for entry in conf.defaults:
        if isinstance(entry, str):
            continue
        (key, value), = entry.items()
        chosen.setdefault(key.split("@")[0], []).append(value)
    for row in KINDS:
        assert row.default in chosen.get(row.name, []), f"conf/config.yaml: {row.name}"


def test_slots_schema_and_pipeline_follow_the_table():
    fields = {f.name for f in dataclasses.fields(RunConfig)}
    pipeline = {f.name for f in dataclasses.fields(Pipeline)}
    for row in KINDS:
        assert row.slot in fields, f"RunConfig has no slot {row.slot}"
        if row.role != Role.TASK:
            assert row.slot in pipeline, f"Pipeline has no {row.slot}"
            assert issubclass(row.interface, object) and row.check
            assert callable(getattr(testing, row.check)), row.check
    assert set(testing.PIPELINE_KINDS) == {k.name for k in component_kinds()}
    assert len({k.name for k in KINDS}) == len(KINDS)


def test_the_registry_has_a_shelf_per_kind():
    registry = Registry()
    assert set(registry._entries) == {k.name for k in KINDS}


@pytest.mark.parametrize("name", sorted(HOOKSPECS))
def test_every_hookspec_is_documented(name):
    doc = inspect.getdoc(HOOKSPECS[name]) or ""
    assert len(doc.split()) >= 8, f"hookspec {name} needs a docstring saying when and with what"


class EveryHook:
    """A plugin implementing every hookspec, recording each call (name, selected arguments)."""

    __name__ = "test_every_hook"

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict]] = []
        for name, spec in HOOKSPECS.items():
            setattr(self, name, self._recorder(name, list(inspect.signature(spec).parameters)))

    def _recorder(self, name: str, params: list[str]):
        # pluggy passes an implementation the arguments its code names, so the recorder must
        # name the hookspec's own parameters
        args = ", ".join(params)
        namespace: dict = {}
        exec(f"def {name}({args}):\n    return record({name!r}, dict({', '.join(f'{p}={p}' for p in params)}))",
             {"record": self._record}, namespace)
        return hookimpl(namespace[name])

    def _record(self, name: str, kwargs: dict):
        self.calls.append((name, kwargs))
        return None  # override_command: no veto; registrations: nothing registered

    def called(self, name: str) -> list[dict]:
        return [kw for n, kw in self.calls if n == name]


def test_every_hookspec_is_called_in_a_run(cache_dir):
    """One plugin implements every hook; building the registry, composing a config and running
    two trials must call each of them, observers in order (on_step_start before each step's
    on_step_end, with the active robots)."""
    from oslkit.app import compose
    from oslkit.plugins import make_plugin_manager
    from oslkit.session import Session

    plugin = EveryHook()
    pm = make_plugin_manager(plugins=[plugin])
    cfg = compose([f"cache_dir={cache_dir}", "output.progress=false", "episode.trials=2",
                   "episode.start.mode=fixed", "episode.start.positions=[[150,-40],[20,12]]"],
                  pm=pm)
    with Session(cfg, pm=pm) as session:
        results = session.run_trials()
    missing = [name for name in HOOKSPECS if not plugin.called(name)]
    assert not missing, f"hooks never called: {missing}"
    starts, ends = plugin.called("on_step_start"), plugin.called("on_step_end")
    assert [c["step"] for c in starts] == [c["step"] for c in ends] == list(range(len(starts)))
    # the robot that starts next to the source ends first and leaves the active set
    short = min(r.steps for r in results)
    assert list(starts[0]["agent_ids"]) == [0, 1] and list(starts[short]["agent_ids"]) == [0]
    order = [n for n, _ in plugin.calls if n.startswith("on_") or n == "override_command"]
    assert order[0] == "on_run_start" and order[1] == "on_episode_start"
    assert order[-2:] == ["on_episode_end", "on_run_end"]
