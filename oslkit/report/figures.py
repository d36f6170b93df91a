"""The report's figures, as PNG bytes: success rates with their 95 % Wilson whiskers (and the
paper's value as a marker), and trajectories in the style of the paper's Figs. 13/14/17/20 — a
few trials per job over the world's time-averaged concentration map, surge and cast segments in
two colours.

The map is the job's own world, rebuilt from its ``config.yaml`` (the world, its plume source
and sensors; the policy, memory and LLM replaced by no-ops, so none is built), once per distinct
world in a report, in a worker thread while earlier figures are drawn. It is kept in the run's
cache folder (``<cache_dir>/report_maps/``, beside the plume's frames; named by the world's
config and the versions of oslkit and of the installed plugins), because the arena's filament
plume averages 200 s of filaments for it (~4 s); the wind-tunnel map reads the frame cache
(~0.2 s). With every map kept, a report loads no plugin.
Where a world cannot be rebuilt (a plugin missing here, a robot run without a field) the
trajectories are drawn without a map, over the config's search area.
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import logging
import math
import os
import tempfile
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import PowerNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from .. import __version__  # noqa: E402
from ..types import SearchArea  # noqa: E402
from .collect import Job, finished_trials, read_steps  # noqa: E402
from .model import ReportModel, job_label  # noqa: E402

__all__ = ["Bar", "Panel", "TrialTrace", "WorldMaps", "build_figures", "panel_for",
           "success_chart", "trajectory_figure"]

log = logging.getLogger(__name__)

SURGE, CAST, OTHER = "#d62728", "#1f77b4", "#6a3d9a"
OUTCOME_MARK = {"success": "tab:green", "timeout": "tab:orange", "out_of_bounds": "tab:red",
                "aborted": "gray"}
#: first-party policies whose actions are oslkit.types.WIND_RELATIVE (0 surge, 1/2 cast) and
#: those whose are not (compass headings): known without loading the plugins; any other
#: policy's action set is asked of the registry
_WIND_RELATIVE_POLICIES = {"moth", "moth_alternate", "llm", "knn"}
_OTHER_POLICIES = {"dqn", "infotaxis", "space_aware_infotaxis", "greedy_map", "mean_distance"}
DPI = 90


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()


# ----------------------------------------------------------------------------- success rates
@dataclass
class Bar:
    group: str
    label: str
    sr: float
    low: float
    high: float
    paper: float | None = None
    incomplete: bool = False


def success_chart(bars: Sequence[Bar]) -> bytes | None:
    """Horizontal bars of success rate with 95 % Wilson whiskers, grouped (one group per
    table); the paper's SR as a black diamond where the row is the paper's."""
    bars = [b for b in bars if not math.isnan(b.sr)]
    if not bars:
        return None
    groups: list[str] = []
    for b in bars:
        if b.group not in groups:
            groups.append(b.group)
    ys, labels, y = [], [], 0.0
    group_y: list[tuple[float, str]] = []
    for g in groups:
        group_y.append((y, g))
        y += 1.0
        for b in (b for b in bars if b.group == g):
            ys.append(y)
            labels.append(b.label + (" (incomplete)" if b.incomplete else ""))
            y += 1.0
        y += 0.4
    ordered = [b for g in groups for b in bars if b.group == g]
    fig, ax = plt.subplots(figsize=(8.5, 0.6 + 0.27 * y))
    sr = np.array([b.sr for b in ordered])
    err = np.array([[b.sr - b.low for b in ordered], [b.high - b.sr for b in ordered]])
    ax.barh(ys, sr, height=0.7, color=["#9ecae1" if b.incomplete else "#3182bd" for b in ordered],
            xerr=np.clip(err, 0, None), error_kw={"ecolor": "black", "capsize": 3, "lw": 1})
    paper = [(b.paper, yy) for b, yy in zip(ordered, ys) if b.paper is not None]
    if paper:
        ax.plot([p for p, _ in paper], [yy for _, yy in paper], "D", color="black", ms=6,
                label="paper")
        ax.legend(loc="lower right", fontsize=8)
    for gy, g in group_y:
        ax.text(0.0, gy, g, fontsize=9, fontweight="bold", va="center")
    ax.set_yticks(ys)
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_ylim(y - 0.2, -0.8)
    ax.set_xlim(0, 1.02)
    ax.set_xlabel("success rate (bars: ours, whiskers: 95 % Wilson interval)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return _png(fig)


# ----------------------------------------------------------------------------- worlds
#: the components that drive a run but not its world: replaced by first-party no-ops when a
#: world is rebuilt for its map, so a job whose policy, memory or LLM cannot be built here (an
#: extra or a server missing) still gets its map
_NEUTRAL = {"encoder": {"name": "none"}, "retriever": {"name": "none"},
            "llm_backend": {"name": "none"}, "policy": {"name": "moth"},
            "actuator": {"name": "kinematic"}, "task": {"name": "evaluate"}}


class WorldMaps:
    """Each job's search area and concentration map, rebuilt once per distinct plume.

    :meth:`prefetch` starts rebuilding them in a worker thread (in the order the figures will
    ask for them), so that a slow one (the arena's filament plume averages its first minute)
    is computed while earlier figures are drawn; numpy releases the GIL in its loops."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self._cache: dict[str, Future] = {}
        self._pool: ThreadPoolExecutor | None = None
        self._pm: Any = None
        self._registry: Any = None
        self._lock = threading.Lock()

    def __enter__(self) -> "WorldMaps":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _plugins(self) -> tuple[Any, Any]:
        with self._lock:
            if self._pm is None:
                from ..plugins import make_plugin_manager
                from ..registry import Registry

                self._pm = make_plugin_manager()
                self._registry = Registry.from_plugin_manager(self._pm)
        return self._pm, self._registry

    def wind_relative(self, job: Job) -> bool:
        """Whether the job's policy acts in oslkit.types.WIND_RELATIVE (0 surge, 1/2 cast)."""
        from ..types import WIND_RELATIVE

        name = job.value("policy.name")
        if not self.enabled or name in _WIND_RELATIVE_POLICIES | _OTHER_POLICIES:
            return name in _WIND_RELATIVE_POLICIES
        try:
            cls = self._plugins()[1].get("policy", str(name)).cls
            action_set = getattr(cls, "action_set", None)
            if action_set is not None and not isinstance(action_set, property):
                return action_set.name == WIND_RELATIVE.name
        except Exception:  # noqa: BLE001 - a plugin missing here: go by the name
            pass
        return name in _WIND_RELATIVE_POLICIES

    @staticmethod
    def _key(job: Job) -> str:
        return json.dumps([job.value("plume_source"), job.value("world"), job.value("sensors"),
                           job.value("platform"), job.value("cache_dir"), job.value("dt_s")],
                          sort_keys=True, default=str)

    def prefetch(self, jobs: Sequence[Job]) -> None:
        """Start rebuilding the maps of these jobs (each distinct one once) in the background."""
        for job in jobs:
            self._future(job, background=True)

    def _future(self, job: Job, background: bool = False) -> Future:
        key = self._key(job)
        future = self._cache.get(key)
        if future is None:
            if background and self.enabled and job.config:
                if self._pool is None:
                    self._pool = ThreadPoolExecutor(max_workers=1,
                                                    thread_name_prefix="oslkit-report-maps")
                future = self._pool.submit(self._build, job)
            else:
                future = Future()
                future.set_result(self._build(job))
            self._cache[key] = future
        return future

    def get(self, job: Job) -> tuple[SearchArea | None, Any]:
        return self._future(job).result()

    def _build(self, job: Job) -> tuple[SearchArea | None, Any]:
        if self.enabled and job.config:
            cached = self._cache_path(job)
            hit = _read_map(cached) if cached is not None else None
            if hit is not None:
                return hit
            from omegaconf import OmegaConf

            from ..session import Session

            pm, registry = self._plugins()
            for config in ({**job.config, **_NEUTRAL}, job.config):
                try:
                    with Session(OmegaConf.create(config), run_dir=None, pm=pm,
                                 registry=registry) as session:
                        world = session.build("world")
                        area, background = world.area, world.background()
                except Exception as exc:  # noqa: BLE001 - any failure: try, then no map
                    log.info("report: no concentration map for job %s from its config (%s: %s)",
                             job.name, exc.__class__.__name__, exc)
                    continue
                if cached is not None:
                    _write_map(cached, area, background)
                return area, background
        return _area_from_config(job), None

    def _cache_path(self, job: Job) -> Path | None:
        """Where the map of this job's world is kept between reports: under the run's own
        cache folder (beside the plume's frames), named by the world's config and the versions
        of oslkit and of the installed plugins; None where the run has no cache folder."""
        cache_dir = job.value("cache_dir")
        if not cache_dir:
            return None
        versions = _plugin_versions()
        digest = hashlib.sha1(f"{__version__} {versions} {self._key(job)}".encode()).hexdigest()
        return Path(str(cache_dir)).expanduser() / "report_maps" / f"{digest[:20]}.npz"


@functools.lru_cache(maxsize=1)
def _plugin_versions() -> str:
    """Every distribution with an ``oslkit`` entry point and its version (read from the
    installed metadata, nothing imported): a plugin upgraded, its maps are made again."""
    try:
        found = {(ep.dist.name, ep.dist.version) for ep in entry_points(group="oslkit")
                 if ep.dist is not None}
    except Exception:  # noqa: BLE001 - odd metadata: no reuse across versions then
        return "?"
    return " ".join(f"{n}={v}" for n, v in sorted(found))


_AREA_FIELDS = ("x_min", "x_max", "y_min", "y_max", "source_x", "source_y", "unit_m")


def _read_map(path: Path) -> tuple[SearchArea, Any] | None:
    try:
        with np.load(path) as data:
            area = SearchArea(*(float(v) for v in data["area"]))
            background = (data["x"], data["y"], data["c"]) if "c" in data.files else None
            return area, background
    except Exception:  # noqa: BLE001 - missing or damaged: rebuild it
        return None


def _write_map(path: Path, area: SearchArea, background: Any) -> None:
    """Write atomically (a report running beside this one reads the old file or the new)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {"area": np.array([getattr(area, f) for f in _AREA_FIELDS])}
        if background is not None:
            arrays.update(x=np.asarray(background[0]), y=np.asarray(background[1]),
                          c=np.asarray(background[2], dtype=np.float32))
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.replace(tmp, path)
    except OSError as exc:  # a read-only cache: the next report rebuilds the map
        log.info("report: cannot keep the map in %s (%s)", path, exc)


def _area_from_config(job: Job) -> SearchArea | None:
    for node in ("world", "plume_source"):
        c = job.value(node) or {}
        try:
            area = SearchArea(float(c["x_min"]), float(c["x_max"]), float(c["y_min"]),
                              float(c["y_max"]), float(c["source_x"]), float(c["source_y"]),
                              float(c.get("unit_m", 0.01)))
        except (KeyError, TypeError, ValueError):
            continue
        return area.mirrored() if c.get("flip") else area
    return None


# ----------------------------------------------------------------------------- trajectories
@dataclass
class TrialTrace:
    trial: int
    outcome: str
    xy: np.ndarray
    actions: np.ndarray


@dataclass
class Panel:
    title: str
    area: SearchArea | None
    background: Any
    traces: list[TrialTrace]
    wind_relative: bool
    success_radius: float | None = None


def panel_for(job: Job, title: str, worlds: WorldMaps, n_trials: int = 3) -> Panel | None:
    """The first ``n_trials`` finished trials of a job (trial numbers: the same starts in every
    job of one seed), or None where it has no steps.csv."""
    steps = job.path / "steps.csv"
    done = finished_trials(job.path)
    if not steps.is_file() or not done:
        return None
    chosen = done[:n_trials]
    try:
        data = read_steps(steps, [t for t, _ in chosen])
    except (OSError, KeyError, StopIteration) as exc:
        log.info("report: cannot read %s (%s)", steps, exc)
        return None
    traces = [TrialTrace(t, outcome, *data[t]) for t, outcome in chosen if t in data]
    if not traces:
        return None
    area, background = worlds.get(job)
    radius = None
    r_m = job.value("episode.success_radius_m")
    if area is not None and r_m:
        radius = float(r_m) / area.unit_m
    return Panel(title, area, background, traces, worlds.wind_relative(job), radius)


def trajectory_figure(panels: Sequence[Panel], ncols: int = 3) -> bytes | None:
    panels = [p for p in panels if p is not None]
    if not panels:
        return None
    ncols = max(1, min(ncols, len(panels)))
    nrows = math.ceil(len(panels) / ncols)
    aspect = 1.0
    areas = [p.area for p in panels if p.area is not None]
    if areas:
        aspect = float(np.median([(a.y_max - a.y_min) / (a.x_max - a.x_min) for a in areas]))
    # a fixed layout in inches (tight_layout measured every tick label: most of the time)
    w, left, right, top, bottom = 2.9, 0.45, 0.1, 0.28, 0.32
    h = w * aspect
    handles = [Line2D([], [], color=SURGE, lw=2, label="surge (action 0)"),
               Line2D([], [], color=CAST, lw=2, label="cast (action 1/2)")]
    if any(not p.wind_relative for p in panels):
        handles.append(Line2D([], [], color=OTHER, lw=2, label="other action sets"))
    handles += [Line2D([], [], ls="", marker="o", mfc="white", mec="black", label="start"),
                Line2D([], [], ls="", marker="X", color="black", label="end (colour: outcome)"),
                Line2D([], [], ls="", marker="*", color="gold", mec="black", ms=10, label="source")]
    legend_cols = max(2, min(len(handles), 2 * ncols))
    legend_in = 0.2 * math.ceil(len(handles) / legend_cols) + 0.1
    cell_w, cell_h = left + w + right, top + h + bottom
    width, height = cell_w * ncols, cell_h * nrows + legend_in
    fig = plt.figure(figsize=(width, height))
    for i, p in enumerate(panels):
        row, col = divmod(i, ncols)
        x0 = col * cell_w + left
        y0 = height - (row + 1) * cell_h + bottom
        ax = fig.add_axes((x0 / width, y0 / height, w / width, h / height))
        _draw_panel(ax, p)
    fig.legend(handles=handles, loc="lower center", ncol=legend_cols, fontsize=7, frameon=False)
    return _png(fig)


def _draw_panel(ax: Any, p: Panel) -> None:
    if p.background is not None:
        x, y, c = p.background
        c = np.asarray(c, dtype=float)
        top = float(np.nanmax(c)) if np.isfinite(c).any() else 0.0
        ax.imshow(c, origin="lower", extent=(x[0], x[-1], y[0], y[-1]), cmap="Greys",
                  aspect="equal", interpolation="nearest", alpha=0.8,
                  norm=PowerNorm(0.5, vmin=0.0, vmax=top if top > 0 else 1.0))
    # one collection of segments and one of markers per panel (an artist per trace was slow)
    segs, colors = [], []
    for tr in p.traces:
        if len(tr.xy) >= 2:
            segs.append(np.stack([tr.xy[:-1], tr.xy[1:]], axis=1))
            a = tr.actions[:-1]
            colors.append(np.where(a == 0, SURGE, np.where(np.isnan(a), "gray", CAST))
                          if p.wind_relative else np.full(len(a), OTHER))
    if segs:
        ax.add_collection(LineCollection(np.concatenate(segs), linewidths=1.2,
                                         colors=list(np.concatenate(colors))))
    starts = np.array([tr.xy[0] for tr in p.traces])
    ends = np.array([tr.xy[-1] for tr in p.traces])
    ax.scatter(starts[:, 0], starts[:, 1], s=16, facecolors="white", edgecolors="black",
               zorder=3)
    ax.scatter(ends[:, 0], ends[:, 1], s=25, marker="X", zorder=3,
               c=[OUTCOME_MARK.get(tr.outcome, "gray") for tr in p.traces])
    if p.area is not None:
        a = p.area
        ax.plot(a.source_x, a.source_y, "*", ms=11, color="gold", mec="black")
        if p.success_radius:
            ax.add_patch(plt.Circle((a.source_x, a.source_y), p.success_radius, fill=False,
                                    ls="--", color="black", lw=0.7))
        ax.set_xlim(a.x_min, a.x_max)
        ax.set_ylim(a.y_min, a.y_max)
    else:
        ax.autoscale()
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(p.title, fontsize=8)
    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.yaxis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=6, length=2, pad=1)


# ----------------------------------------------------------------------------- all of them
def build_figures(model: ReportModel, *, maps: bool = True,
                  trials_per_panel: int = 3) -> dict[str, bytes]:
    """The report's PNGs: "success" (the chart of every row) and one trajectory figure per
    section (its key), for the sections with a job that has results."""
    pngs: dict[str, bytes] = {}
    drawn = [[row for row in section.rows if row.job is not None and row.job.has_results]
             for section in model.sections]
    with WorldMaps(enabled=maps) as worlds:
        worlds.prefetch([row.job for rows in drawn for row in rows])  # while the chart is drawn
        bars = []
        for section in model.sections:
            # a pooled row (several seeds' trials) is a bar of its own, not a trajectory panel
            for row in (r for r in section.rows if r.has_results):
                s = row.summary
                if row.pooled is not None:
                    label = f"{row.label} [{row.pooled.label}]"
                    incomplete = bool(row.pooled.incomplete)
                else:
                    label = (f"{row.label} [{row.job.name}]" if row.config is not None
                             else job_label(row.job))
                    incomplete = row.job.status == "incomplete"
                bars.append(Bar(section.title.split(":")[0], label, s.success_rate,
                                s.success_ci_low, s.success_ci_high,
                                row.paper.sr if row.paper else None, incomplete))
        chart = success_chart(bars)
        if chart is not None:
            pngs["success"] = chart
        for section, rows in zip(model.sections, drawn):
            panels = [panel_for(row.job, f"{row.label} [job {row.job.name}]", worlds,
                                trials_per_panel)
                      for row in rows]
            png = trajectory_figure([p for p in panels if p is not None])
            if png is not None:
                pngs[section.key] = png
    return pngs
