"""A session: a composed config turned into built components, ready to run.

:class:`Session` is also the Python API for people who do not want the command line::

    from oslkit import Session, compose
    with Session(compose(["+experiment=original_moth", "episode.trials=10"])) as s:
        results = s.run_trials()
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from .config import RunConfig, StartConfig, StartMode, component_config, run_config
from .errors import ConfigError
from .extras import check_dependencies
from .hookspecs import hookimpl
from .interfaces import BuildContext, Component
from .kinds import Kind, build_order, component_kinds, slots
from .lifecycle import RunLifecycle
from .loop import REQUIRED_CHANNELS, EpisodeSpec, Pipeline, run_batch
from .motion import MotionModel
from .plugins import PluginManager, make_plugin_manager
from .records import RunInfo, TrialResult
from .registry import Registry
from .safety import Geofence, fence_area
from .seeding import rng_for
from .types import SearchArea

__all__ = ["Session", "check_start_positions", "check_success_radius", "resolve_start"]

log = logging.getLogger(__name__)



class Session:
    """Builds the components of a composed config and runs trials with them.

    Args:
        cfg: a composed run config (from Hydra, or :func:`oslkit.compose`).
        run_dir: where outputs go (None: nothing is written by observers that need a folder).
        pm: a plugin manager; a fresh one is made from the installed entry points if None.
    """

    def __init__(self, cfg: DictConfig, run_dir: Path | None = None,
                 pm: PluginManager | None = None, registry: Registry | None = None) -> None:
        self.cfg = cfg
        self.pm = pm if pm is not None else make_plugin_manager()
        self.registry = registry if registry is not None else Registry.from_plugin_manager(self.pm)
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.run: RunConfig = run_config(cfg)
        self.cache_dir = Path(self.run.cache_dir).expanduser()
        self._pipeline: Pipeline | None = None
        self._components: dict[str, Component] = {}
        self._building: list[str] = []  # the slots being built, innermost last
        self._motion_model: MotionModel | None = None
        self._start: StartConfig | None = None
        self.validate()

    # ------------------------------------------------------------------ building
    def _node(self, slot: str) -> Any:
        return OmegaConf.select(self.cfg, slot) if "." in slot else self.cfg.get(slot)

    def validate(self) -> None:
        """Check every component's config (its own checks included), that every slot a
        chosen component ``requires`` is set, and that the libraries the chosen components and
        the task declare (``dependencies``) are installed, without building or importing
        anything; fix the build order.

        Raises:
            ConfigError: a config mistake (the first one found).
            MissingDependencyError: every library the run lacks, in one message.
        """
        def chosen_name(node: Any) -> str:  # the option a slot chose: dqn for policy=dqn
            return str(node["name"] if isinstance(node, (dict, DictConfig)) else node)

        requires: dict[str, tuple[str, ...]] = {}
        self._classes: dict[str, type] = {}
        #: (what the user chose, e.g. "policy=dqn"; its class; its typed config)
        choices: list[tuple[str, type, Any]] = []
        slot_kinds = slots((self.cfg.get("sensors") or {}).keys())
        #: the run's component slots and their kinds (sensors: one slot per key)
        self._kinds: dict[str, Kind] = dict(slot_kinds)
        for slot, row in slot_kinds:
            cls, config = component_config(self._node(slot), row.name, slot, self.registry)
            self._classes[slot] = cls
            choices.append((f"{slot}={chosen_name(self._node(slot))}", cls, config))
            requires[slot] = tuple(getattr(cls, "requires", ()))
            for needed in requires[slot]:
                chosen = str((self.cfg.get(needed) or {}).get("name", "none"))
                if chosen == "none":
                    options = [n for n in self.registry.names(needed) if n != "none"]
                    raise ConfigError(
                        f"{slot}={self._node(slot)['name']} needs {needed} to be set, but "
                        f"{needed}=none; choose one of: {', '.join(options) or '(none installed)'}")
        if self.cfg.get("task") is not None:
            task_cls, task_config = component_config(self.cfg.task, "task", "task", self.registry)
            choices.append((f"task={chosen_name(self.cfg.task)}", task_cls, task_config))
        # after the config checks (a misspelt key is the first thing to fix), before any build
        check_dependencies(choices)
        try:
            self.build_order = build_order(slot_kinds, requires)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def _context(self, slot: str) -> BuildContext:
        return BuildContext(slot=slot, rng=rng_for(self.run.seed, slot), dt_s=self.run.dt_s,
                            cache_dir=self.cache_dir, run_dir=self.run_dir,
                            components=dict(self._components), resolve=self._dependency)

    def _dependency(self, slot: str) -> Component:
        """Build ``slot`` because a component being built asked for it."""
        if slot in self._building:
            raise ConfigError(f"components need each other in a cycle: "
                              f"{' → '.join([*self._building, slot])}")
        if slot == "motion":
            return self.motion_model()
        if slot not in self._kinds:
            raise ConfigError(f"a component asked for {slot!r}, which is not a component slot "
                              f"of this run ({', '.join(self._kinds)})")
        return self.build(slot, self._kinds[slot].name, self._node(slot))

    def build(self, slot: str, kind: str | None = None, node: Any = None) -> Component:
        """Build (once) the component configured at ``slot``."""
        if slot in self._components:
            return self._components[slot]
        kind = kind or slot
        node = self.cfg.get(slot) if node is None else node
        cls, config = component_config(node, kind, slot, self.registry)
        name = str(node["name"]) if node is not None and "name" in node else kind
        self._building.append(slot)
        try:
            component = cls(config, self._context(slot))
        except (ValueError, LookupError) as exc:
            raise ConfigError(f"{slot} ({kind} {name!r}): {exc}") from None
        finally:
            self._building.pop()
        component.name = name  # the registered name, also when a class is registered twice
        self._components[slot] = component
        return component

    @property
    def pipeline(self) -> Pipeline:
        """The built pipeline (built on first use, in dependency order)."""
        if self._pipeline is None:
            for slot in self.build_order:
                self.build(slot, self._kinds[slot].name, self._node(slot))
            sensors = {slot.split(".", 1)[1]: c for slot, c in self._components.items()
                       if slot.startswith("sensors.")}
            provided = {ch for s in sensors.values() for ch in type(s).channels}
            missing = [ch for ch in REQUIRED_CHANNELS if ch not in provided]
            if missing:
                raise ConfigError(
                    f"sensors: no configured sensor provides {missing}; configured: "
                    + ", ".join(f"{k}={s.name} ({', '.join(type(s).channels)})"
                                for k, s in sensors.items()))
            single = {row.name: self._components[row.name] for row in component_kinds()
                      if not row.many}
            self._pipeline = Pipeline(sensors=sensors, **single)
            self.check_starts()
        return self._pipeline

    def check_starts(self) -> None:
        """Raise ConfigError when the start poses leave the map (or the geofence), or all lie
        within the success radius; builds only the world."""
        area = self.build("world").area
        check_start_positions(self.start_config, area, self.run.episode.geofence_margin_m)
        check_success_radius(self.start_config, area, self.run.episode.success_radius_m)

    @property
    def start_config(self) -> StartConfig:
        """``episode.start`` as the run uses it on this map (:func:`resolve_start`: the default
        start ranges give way to ranges chosen from the map where they do not fit it)."""
        if self._start is None:
            self._start, why = resolve_start(self.run.episode.start, self.build("world").area)
            if why:
                log.info("%s", why)
        return self._start

    # ------------------------------------------------------------------ running
    def decision_period(self) -> tuple[int, str]:
        """(the decision period in steps, where it comes from).

        ``episode.decision_period_steps`` when set; else the largest
        ``suggested_decision_period_steps`` of the policy and the slots it requires (transitively:
        the LLM policy requires llm_backend, whose bundled CPU model suggests 5); else 1.
        """
        configured = self.run.episode.decision_period_steps
        if configured is not None:
            return int(configured), "episode.decision_period_steps"
        seen, todo, best = set(), ["policy"], (1, "")
        while todo:
            slot = todo.pop()
            cls = self._classes.get(slot)
            if slot in seen or cls is None:
                continue
            seen.add(slot)
            todo += list(getattr(cls, "requires", ()))
            suggestion = getattr(cls, "suggested_decision_period_steps", None)
            if suggestion and suggestion > best[0]:
                name = (self._node(slot) or {}).get("name", slot)
                best = (int(suggestion), f"suggested by {slot}={name}")
        return best

    def motion_model(self) -> MotionModel:
        """The run's motion model (what ``context.motion`` gives a component)."""
        if self._motion_model is None:
            self._motion_model = MotionModel(self.build("actuator"), self.run.motion,
                                             self.decision_period()[0])
        return self._motion_model

    def episode_spec(self) -> EpisodeSpec:
        ep, area = self.run.episode, self.pipeline.world.area
        return EpisodeSpec.from_config(dt_s=self.run.dt_s, time_limit_s=ep.time_limit_s,
                                       success_radius_m=ep.success_radius_m, unit_m=area.unit_m,
                                       motion=self.run.motion, record_steps=self.run.output.records,
                                       decision_period_steps=self.decision_period()[0])

    def start_poses(self, n_trials: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Start positions (N, 2) and headings (N,) of every trial, drawn up front so that trial
        i starts at the same place whatever the batch size."""
        st = self.start_config
        n = n_trials or self.run.episode.trials
        if st.mode == StartMode.fixed:
            pts = np.asarray(st.positions, dtype=float)
            start = pts[np.arange(n) % len(pts)]
        else:
            rng = rng_for(self.run.seed, "episode.start")
            start = np.stack([rng.uniform(*st.x_range, size=n), rng.uniform(*st.y_range, size=n)], 1)
        return start, np.full(n, np.deg2rad(st.heading_deg))

    def _geofence(self) -> Geofence | None:
        margin = self.run.episode.geofence_margin_m
        if margin is None:
            return None
        area = self.build("world").area
        # checked with the start poses when the pipeline (or the RL environment) was built
        return Geofence(area, float(margin), self.build("actuator"))

    def run_info(self, components: Mapping[str, Any] | None = None,
                 mode: str = "evaluation") -> RunInfo:
        """The run as observers see it; ``components``: those of the run (default: the whole
        pipeline's)."""
        if components is None:
            components = self.pipeline.components()
        n_trials = self.run.episode.trials if mode == "evaluation" else 0
        return RunInfo(config=self.cfg, run_dir=self.run_dir, area=self.build("world").area,
                       n_trials=n_trials, components=dict(components), mode=mode)

    def run_lifecycle(self, *, observers: Sequence[object] = (),
                      components: Mapping[str, Any] | None = None,
                      mode: str = "evaluation") -> RunLifecycle:
        """The run's lifecycle (:mod:`oslkit.lifecycle`): the core geofence, the components
        that observe, and ``observers``, registered for the run, around ``on_run_start`` and
        ``on_run_end``. Every way of driving robots goes through it.

        Args:
            observers: more plugin objects for the run only (e.g. a result collector).
            components: the run's built components (default: the whole pipeline, policy
                included); the RL environment passes the ones it uses.
            mode: ``"evaluation"`` (trials) or ``"environment"`` (an RL environment, whose
                episodes are open-ended: ``RunInfo.n_trials`` is 0).
        """
        info = self.run_info(components, mode)
        fence = self._geofence()
        monitors: list[object] = [] if fence is None else [fence]
        watching = _observing_components(info.components.values(), self.pm)
        return RunLifecycle(self.pm, info, [*observers, *monitors, *watching])

    def run_trials(self, trial_ids: Sequence[int] | None = None) -> list[TrialResult]:
        """Run the configured trials in batches; observers see every stage.

        A KeyboardInterrupt, or an error raised by a component, stops the run after
        ``on_run_end(interrupted=True)``: the trials that finished are in ``self.results`` (and
        on disk, if a recorder is registered).
        """
        pipeline, spec = self.pipeline, self.episode_spec()
        start, heading = self.start_poses()
        ids = np.arange(len(start)) if trial_ids is None else np.asarray(trial_ids)
        size = self.run.episode.batch_size or len(ids)
        self.results: list[TrialResult] = []
        lifecycle = self.run_lifecycle(observers=[_Collector(self.results)])
        lifecycle.attach()
        hook = self.pm.hook
        interrupted = False
        try:
            with pipeline.platform:  # connected for the run, disconnected on every path
                try:
                    lifecycle.start()
                    for lo in range(0, len(ids), size):
                        chunk = ids[lo: lo + size]
                        run_batch(pipeline, spec, start[chunk], heading[chunk], chunk, hook)
                finally:  # robots at rest before the connection goes, whatever happened
                    pipeline.actuator.stop()
        except BaseException:  # Ctrl-C, or a component that gave up (a failed service)
            interrupted = True
            raise
        finally:
            self.results.sort(key=lambda r: r.trial)
            lifecycle.end(self.results, interrupted=interrupted)
        return self.results

    def close(self) -> None:
        for component in reversed(list(self._components.values())):
            try:
                component.close()
            except Exception:  # closing must not hide the run's own outcome
                log.exception("closing %s failed", type(component).__name__)
        self._components.clear()
        self._pipeline = None

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class _Collector:
    """Collects results as episodes end, so an interrupted run still has every finished trial."""

    def __init__(self, into: list[TrialResult]) -> None:
        self.into = into

    @hookimpl
    def on_episode_end(self, results: Sequence[TrialResult]) -> None:
        self.into.extend(results)


#: the schema's default start ranges (:class:`oslkit.config.StartConfig`), made for the wind
#: tunnel's map
_DEFAULT_RANGES = (StartConfig().x_range, StartConfig().y_range)


def resolve_start(start: StartConfig, area: SearchArea) -> tuple[StartConfig, str | None]:
    """(the start config to use on ``area``, why it differs from ``start``, or None).

    Random starts with the schema's default ranges (x 100…190, y −80…80: the downwind half
    of the wind tunnel) that do not fit ``area`` — a measured field a few centimetres wide —
    are replaced by ranges chosen from the map: the half of the map farther from the source
    along x (to 5 % of the width from the far edge) and the middle three quarters of its
    height. Ranges the user set (any other values), fixed starts and default ranges that fit
    are kept, so every run whose starts fit is unchanged.
    """
    if start.mode != StartMode.random or (list(start.x_range), list(start.y_range)) != (
            list(_DEFAULT_RANGES[0]), list(_DEFAULT_RANGES[1])):
        return start, None
    corners = np.array([[start.x_range[0], start.y_range[0]],
                        [start.x_range[1], start.y_range[1]]])
    if area.contains(corners).all():
        return start, None
    width, height = area.x_max - area.x_min, area.y_max - area.y_min
    mid_x = area.x_min + width / 2
    if area.source_x <= mid_x:  # the source on the low-x side: start on the high-x half
        x_range = [mid_x, area.x_max - 0.05 * width]
    else:
        x_range = [area.x_min + 0.05 * width, mid_x]
    mid_y = area.y_min + height / 2
    y_range = [mid_y - 0.375 * height, mid_y + 0.375 * height]
    chosen = dataclasses.replace(start, x_range=[float(v) for v in x_range],
                                 y_range=[float(v) for v in y_range])
    why = (f"episode.start: the default start ranges x {start.x_range[0]:g}…"
           f"{start.x_range[1]:g}, y {start.y_range[0]:g}…{start.y_range[1]:g} do not fit this "
           f"map ({area.describe()}); robots start in x {x_range[0]:.4g}…{x_range[1]:.4g}, "
           f"y {y_range[0]:.4g}…{y_range[1]:.4g} (the half of the map away from the source); "
           f"set episode.start.x_range and y_range to choose")
    return chosen, why


def check_start_positions(start: StartConfig, area: SearchArea,
                          geofence_margin_m: float | None = None) -> None:
    """Raise ConfigError when a configured start position (or range) leaves the map, or the
    geofence (``episode.geofence_margin_m``) when there is one."""
    if geofence_margin_m is not None:
        try:
            fence = fence_area(area, float(geofence_margin_m))
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        check_start_positions(start, area)
        area = fence
        where = f"the geofence, {geofence_margin_m:g} m inside the map's edges"
    else:
        where = "the map"
    if start.mode == StartMode.fixed:
        pts = np.asarray(start.positions, dtype=float)
        bad = pts[~area.contains(pts)]
        if len(bad):
            raise ConfigError(f"episode.start.positions: {bad.tolist()} lie outside {where} "
                              f"({area.describe()})")
    else:
        corners = np.array([[start.x_range[0], start.y_range[0]],
                            [start.x_range[1], start.y_range[1]]])
        if not area.contains(corners).all():
            raise ConfigError(
                f"episode.start.x_range={list(start.x_range)}, y_range={list(start.y_range)} "
                f"reach outside {where} ({area.describe()}); choose ranges inside it")


def check_success_radius(start: StartConfig, area: SearchArea, success_radius_m: float) -> None:
    """Raise ConfigError when every start lies within the success radius of the source: every
    trial would succeed at its first step, and the run would measure nothing."""
    if start.mode == StartMode.fixed:
        pts = np.asarray(start.positions, dtype=float).reshape(-1, 2)
    else:
        (x0, x1), (y0, y1) = start.x_range, start.y_range
        pts = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]], dtype=float)
    farthest_m = float(np.hypot(*(pts - area.source).T).max()) * area.unit_m
    if len(pts) and farthest_m <= success_radius_m:
        raise ConfigError(
            f"episode.success_radius_m={success_radius_m:g} reaches every start (the farthest "
            f"is {farthest_m:.3g} m from the source on a map {area.describe()}): every trial "
            f"would succeed at once; choose a radius smaller than {farthest_m:.3g} m")


def _observing_components(components: Iterable[Any], pm: Any) -> list[Component]:
    """The components that observe the run: those with methods marked ``@oslkit.hookimpl``
    (e.g. a policy that draws its belief maps at ``on_episode_end``), registered for the run's
    duration like any observer. A component registered already (by a plugin) is left alone."""
    hooks = [name for name in vars(pm.hook) if not name.startswith("_")]
    out: list[Component] = []
    for component in components:
        if component is None or pm.is_registered(component) or component in out:
            continue
        # only the hook names are looked up: getattr on any other name could run a property
        if any(callable(getattr(type(component), name, None))
               and pm.parse_hookimpl_opts(component, name) is not None for name in hooks):
            out.append(component)
    return out
