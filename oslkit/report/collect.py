"""Reading run folders: a single run (``summary.csv`` / ``trials.csv`` / ``config.yaml`` in the
folder itself) or a sweep (Hydra's ``multirun/<time>/``, one numbered folder per job), also one
that was interrupted.

A job with ``summary.csv`` is summarised from it (the numbers are the run's own). A job that
stopped before writing one is summarised from ``trials.csv`` with :func:`oslkit.metrics.summarize`.
A job whose finished trials are fewer than its ``episode.trials`` is *incomplete* (an interrupted
run writes a summary of what it kept); a job folder with neither file is *not run*. Each job's
``provenance.json`` (what made it: :mod:`oslkit.provenance`) is read as it is, None where the
folder has none.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from ..errors import OslkitError
from ..metrics import Summary, summarize
from ..provenance import read as read_provenance
from ..records import TrialResult
from ..types import Outcome

__all__ = ["Collection", "Job", "ReportError", "collect", "read_trials", "read_steps"]

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: the columns of trials.csv that are not per-trial counters
_TRIAL_FIELDS = {"trial", "outcome", "success", "steps", "decisions", "time_s", "distance_m",
                 "straight_line_m", "path_efficiency", "start_x", "start_y", "final_x", "final_y",
                 "reason"}
#: how deep below the given folder job folders are looked for (multirun/<date>/<time>/<job>)
_MAX_DEPTH = 3


class ReportError(OslkitError):
    """The folder given to the report is no run or sweep folder (exit status 2)."""


@dataclass
class Job:
    """One run of a sweep (or the run itself): where it is, what it was and how far it got."""

    name: str
    path: Path
    #: "complete", "incomplete", "not run" or "unreadable"
    status: str
    config: dict = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)
    summary: Summary | None = None
    expected_trials: int | None = None
    #: trials that ran to an end (aborted ones included)
    done_trials: int = 0
    #: where the summary's numbers come from: "summary.csv" or "trials.csv"
    source: str = ""
    note: str = ""
    finished_at: float | None = None
    #: the folder's provenance.json (versions, commit, machine, LLM, command); None: not
    #: recorded (a folder made before oslkit wrote it)
    provenance: dict | None = None

    @property
    def experiment(self) -> str:
        return str(self.config.get("experiment")
                   or (self.summary.experiment if self.summary else "") or "")

    @property
    def has_results(self) -> bool:
        return self.summary is not None and self.summary.trials + self.summary.aborted > 0

    @property
    def has_decisions(self) -> bool:
        return (self.path / "decisions.jsonl").is_file()

    @property
    def status_text(self) -> str:
        """"complete", "incomplete: 3 of 10 trials", "not run", "unreadable: …"."""
        if self.status == "incomplete":
            return f"incomplete: {self.done_trials} of {self.expected_trials or '?'} trials"
        if self.status == "unreadable":
            return f"unreadable: {self.note}"
        return self.status

    def value(self, dotted: str, default: Any = None) -> Any:
        """A value of the resolved config by its dotted key (``policy.episodes``)."""
        node: Any = self.config
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return node

    @property
    def label_overrides(self) -> list[str]:
        """The overrides that say what the job is: all but the experiment (shown apart) and
        output settings."""
        return [o for o in self.overrides
                if not o.lstrip("+~").startswith(("experiment=", "output.", "hydra.",
                                                   "cache_dir="))]


@dataclass
class Collection:
    """The jobs found under a folder."""

    folder: Path
    #: "run" (the folder is one run) or "sweep"
    kind: str
    jobs: list[Job]
    #: a sweep folder's own provenance.json (the command that launched it); None for a run
    #: folder (its job's is the job's) or where none was recorded
    provenance: dict | None = None

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for job in self.jobs:
            out[job.status] = out.get(job.status, 0) + 1
        return out


# ----------------------------------------------------------------------------- finding jobs
_MARKERS = ("summary.csv", "trials.csv", "config.yaml", ".hydra")
_SWEEP_MARKERS = ("multirun.yaml", "sweep_summary.csv")


def _is_job(path: Path) -> bool:
    return any((path / m).exists() for m in _MARKERS)


def natural(path: Path) -> tuple:
    """A sort key: ``2`` before ``10``, ``t4_moth_s2`` before ``t4_moth_s10``."""
    return tuple((0, int(t), "") if t.isdigit() else (1, 0, t)
                 for t in re.split(r"(\d+)", path.name) if t)


def _subdirs(path: Path) -> list[Path]:
    try:
        return sorted((p for p in path.iterdir() if p.is_dir() and not p.name.startswith(".")),
                      key=natural)
    except OSError:
        return []


def _find_jobs(folder: Path, depth: int = 0) -> list[Path]:
    children = _subdirs(folder)
    sweep_here = (any((folder / m).exists() for m in _SWEEP_MARKERS)
                  or any(c.name.isdigit() and _is_job(c) for c in children))
    found: list[Path] = []
    for child in children:
        if _is_job(child) or (sweep_here and child.name.isdigit()):
            found.append(child)  # a numbered folder of a sweep with nothing in it: not run
        elif depth < _MAX_DEPTH:
            found.extend(_find_jobs(child, depth + 1))
    return found


def collect(folder: Path) -> Collection:
    """The run or the jobs of the sweep in ``folder``; :class:`ReportError` when it is no
    folder or holds no run."""
    folder = Path(folder)
    if not folder.exists():
        raise ReportError(f"{folder} does not exist")
    if not folder.is_dir():
        raise ReportError(f"{folder} is not a folder (give a run folder or a sweep folder)")
    if _is_job(folder) and not any((folder / m).exists() for m in _SWEEP_MARKERS):
        return Collection(folder, "run", [read_job(folder, folder.name or ".")])
    paths = _find_jobs(folder)
    if not paths:
        raise ReportError(f"{folder} holds no runs: no summary.csv, trials.csv or config.yaml "
                          f"in it or in its job folders")
    jobs = [read_job(p, p.relative_to(folder).as_posix()) for p in paths]
    return Collection(folder, "sweep", jobs, read_provenance(folder))


# ----------------------------------------------------------------------------- reading a job
def _load_yaml(path: Path) -> Any:
    with open(path, encoding="utf-8") as fh:
        return yaml.load(fh, Loader=_Loader)


def read_job(path: Path, name: str) -> Job:
    job = Job(name=name, path=path, status="not run", provenance=read_provenance(path))
    try:
        if (path / "config.yaml").is_file():
            job.config = _load_yaml(path / "config.yaml") or {}
        elif (path / ".hydra" / "config.yaml").is_file():
            job.config = _load_yaml(path / ".hydra" / "config.yaml") or {}
        if (path / ".hydra" / "overrides.yaml").is_file():
            job.overrides = [str(o) for o in (_load_yaml(path / ".hydra" / "overrides.yaml") or [])]
    except (OSError, yaml.YAMLError) as exc:
        job.status, job.note = "unreadable", f"config: {exc.__class__.__name__}: {exc}"
        return job
    trials = episode_trials(job.config)
    job.expected_trials = trials
    summary_csv, trials_csv = path / "summary.csv", path / "trials.csv"
    try:
        if summary_csv.is_file():
            with open(summary_csv, newline="", encoding="utf-8") as fh:
                rows = list(csv.DictReader(fh))
            if not rows:
                raise ValueError("summary.csv has no row")
            job.summary, job.source = Summary.from_row(rows[0]), "summary.csv"
            job.finished_at = summary_csv.stat().st_mtime
        elif trials_csv.is_file():
            results = read_trials(trials_csv)
            job.summary = summarize(results, job.experiment)
            job.source = "trials.csv"
            job.finished_at = trials_csv.stat().st_mtime
    except (OSError, ValueError, KeyError, TypeError) as exc:
        job.status, job.note = "unreadable", f"{exc.__class__.__name__}: {exc}"
        job.summary = None
        return job
    if job.summary is None:
        return job
    job.done_trials = job.summary.trials + job.summary.aborted
    if trials is not None and job.done_trials < trials:
        job.status = "incomplete"
    elif trials is None and job.source == "trials.csv":
        job.status = "incomplete"  # no summary and no config saying how many were asked for
    else:
        job.status = "complete"
    if job.source == "trials.csv":
        job.note = "summarised from trials.csv (the run wrote no summary.csv)"
    return job


def episode_trials(config: dict) -> int | None:
    value = (config.get("episode") or {}).get("trials") if isinstance(config, dict) else None
    try:
        return int(value) if value is not None else None
    except (TypeError, ValueError):
        return None


def _float(text: str | None) -> float:
    if text is None or text == "":
        return float("nan")
    return float(text)


def read_trials(path: Path) -> list[TrialResult]:
    """The trials of a ``trials.csv`` as :class:`TrialResult` (without trajectories); a row that
    was cut off mid-write (a crash) is skipped."""
    out: list[TrialResult] = []
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        counter_names = [c for c in (reader.fieldnames or []) if c not in _TRIAL_FIELDS]
        for row in reader:
            try:
                counters = {c: int(float(row[c])) for c in counter_names
                            if row.get(c) not in (None, "")}
                start = np.array([_float(row.get("start_x")), _float(row.get("start_y"))])
                final = np.array([_float(row.get("final_x")), _float(row.get("final_y"))])
                out.append(TrialResult(
                    trial=int(row["trial"]), outcome=Outcome(row["outcome"]),
                    steps=int(float(row["steps"])), time_s=float(row["time_s"]),
                    distance_m=float(row["distance_m"]),
                    straight_line_m=_float(row.get("straight_line_m")),
                    start=start, final=final, trajectory=np.zeros((0, 2)),
                    counters=counters, decisions=int(float(row.get("decisions") or 0)),
                    reason=row.get("reason") or ""))
            except (KeyError, ValueError, TypeError):
                continue
    return out


def read_steps(path: Path, trials: Iterable[int]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Positions (n, 2) and actions (n,) of the given trials from ``steps.csv`` (the action of
    row k moves the robot from row k to row k + 1; NaN where none is recorded)."""
    wanted = {int(t) for t in trials}
    rows: dict[int, list[tuple[float, float, float]]] = {t: [] for t in wanted}
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if not header:
            return {}
        col = {name: i for i, name in enumerate(header)}
        it, ix, iy = col["trial"], col["x"], col["y"]
        ia = col.get("action")
        for rec in reader:
            try:
                t = int(rec[it])
            except (ValueError, IndexError):
                continue
            if t not in wanted:
                continue
            try:
                action = float(rec[ia]) if ia is not None and rec[ia] != "" else math.nan
                rows[t].append((float(rec[ix]), float(rec[iy]), action))
            except (ValueError, IndexError):
                continue
    out = {}
    for t, values in rows.items():
        if values:
            arr = np.asarray(values, dtype=float)
            out[t] = (arr[:, :2], arr[:, 2])
    return out


def finished_trials(path: Path) -> list[tuple[int, str]]:
    """(trial, outcome) of every finished trial in ``trials.csv``, in trial order."""
    if not (path / "trials.csv").is_file():
        return []
    try:
        return sorted((r.trial, r.outcome.value) for r in read_trials(path / "trials.csv"))
    except OSError:
        return []


def file_times(jobs: Iterable[Job]) -> tuple[float | None, float | None]:
    """The earliest and latest time a job of these finished (file modification times)."""
    times = [j.finished_at for j in jobs if j.finished_at is not None]
    return (min(times), max(times)) if times else (None, None)

