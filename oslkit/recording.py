"""Writing results as they happen: per-trial and per-step CSV files, summaries, sweep summaries.

:class:`TrialRecorder` is an observer plugin: it appends each trial to ``trials.csv`` and its
steps to ``steps.csv`` at the step the episode ends (flushed), so a run stopped by Ctrl-C or a
crash keeps every trial it finished.
"""

from __future__ import annotations

import csv
import json
import io
import logging
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from omegaconf import OmegaConf

from .hookspecs import hookimpl
from .metrics import Summary, markdown_table, summary_markdown, summary_rows
from .records import RunInfo, TrialResult

__all__ = ["DecisionRecorder", "SweepSummary", "TrialRecorder", "atomic_write_text", "read_decisions",
           "write_summary"]

log = logging.getLogger(__name__)

#: ``path_efficiency`` is empty for trials that did not find the source (it means nothing there);
#: ``reason`` says why an aborted (or geofenced) trial ended, empty for the others
TRIAL_COLUMNS = ("trial", "outcome", "success", "steps", "decisions", "time_s", "distance_m",
                 "straight_line_m", "path_efficiency", "start_x", "start_y", "final_x", "final_y",
                 "reason")


def atomic_write_text(path: Path, text: str) -> None:
    """Write a file so that readers see the old or the new content, never half of it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)


class TrialRecorder:
    """Observer that writes ``trials.csv`` and (optionally) ``steps.csv`` into ``run_dir``."""

    def __init__(self, run_dir: Path, *, steps: bool = True) -> None:
        self.run_dir = Path(run_dir)
        self.write_steps = steps
        self._trials_fh: Any = None
        self._steps_fh: Any = None
        self._step_header: list[str] | None = None
        self._counter_names: list[str] | None = None
        self._open = False  # between on_run_start and on_run_end

    @property
    def trials_path(self) -> Path:
        return self.run_dir / "trials.csv"

    @property
    def steps_path(self) -> Path:
        return self.run_dir / "steps.csv"

    @hookimpl
    def on_run_start(self, run: RunInfo) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        # the files are created with the first trial that ends (its counters make the header),
        # so a run stopped before that leaves none rather than an empty one; a previous run's
        # files in a reused folder go now, so that they cannot pass for this run's
        for path in (self.trials_path, self.steps_path):
            path.unlink(missing_ok=True)
        self._open = True

    @hookimpl
    def on_episode_end(self, results: Sequence[TrialResult]) -> None:
        if not self._open or not results:
            return
        if self._trials_fh is None:
            self._trials_fh = open(self.trials_path, "w", newline="", encoding="utf-8")
            if self.write_steps:
                self._steps_fh = open(self.steps_path, "w", newline="", encoding="utf-8")
        if self._counter_names is None:
            self._counter_names = sorted(results[0].counters)
            csv.writer(self._trials_fh).writerow([*TRIAL_COLUMNS, *self._counter_names])
        writer = csv.writer(self._trials_fh)
        for r in results:
            efficiency = r.path_efficiency
            writer.writerow([r.trial, r.outcome.value, int(r.success), r.steps, r.decisions,
                             f"{r.time_s:g}", f"{r.distance_m:.6g}", f"{r.straight_line_m:.6g}",
                             "" if efficiency is None else f"{efficiency:.6g}",
                             f"{r.start[0]:.6g}", f"{r.start[1]:.6g}",
                             f"{r.final[0]:.6g}", f"{r.final[1]:.6g}", r.reason,
                             *[r.counters.get(c, 0) for c in self._counter_names]])
        self._trials_fh.flush()
        if self._steps_fh is not None:
            self._write_steps(results)

    def _write_steps(self, results: Sequence[TrialResult]) -> None:
        if self._step_header is None:
            self._step_header = list(results[0].columns)
            self._steps_fh.write(",".join(["trial", "step", *self._step_header]) + "\n")
        buf = io.StringIO()
        for r in results:
            n = r.steps + 1
            block = np.column_stack([np.full(n, r.trial), np.arange(n)]
                                    + [r.columns.get(c, np.full(n, np.nan)) for c in self._step_header])
            np.savetxt(buf, block, delimiter=",", fmt=["%d", "%d"] + ["%.6g"] * len(self._step_header))
        self._steps_fh.write(buf.getvalue())
        self._steps_fh.flush()

    @hookimpl
    def on_run_end(self, run: RunInfo, results: Sequence[TrialResult], interrupted: bool) -> None:
        for fh in (self._trials_fh, self._steps_fh):
            if fh is not None:
                fh.close()
        self._trials_fh = self._steps_fh = None
        self._open = False


def write_summary(summary: Summary, run_dir: Path) -> tuple[Path, Path]:
    """``summary.csv`` (machine-readable; a missing value, such as the path efficiency of a run
    without a success, is an empty cell) and ``summary.md`` (the printed table)."""
    row = {k: "" if v is None or (isinstance(v, float) and math.isnan(v)) else v
           for k, v in summary.as_dict().items()}
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(row))
    writer.writeheader()
    writer.writerow(row)
    csv_path, md_path = run_dir / "summary.csv", run_dir / "summary.md"
    atomic_write_text(csv_path, buf.getvalue())
    atomic_write_text(md_path, summary_markdown([summary]) + "\n")
    return csv_path, md_path


try:  # Hydra's callback base; oslkit's sweep summary hooks into multirun through it
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover - Hydra is a hard dependency
    Callback = object  # type: ignore[assignment,misc]


class SweepSummary(Callback):
    """Hydra callback: after a multirun, collect every job's summary into
    ``sweep_summary.csv`` and ``sweep_summary.md`` in the sweep folder, one row per job with
    the job's overrides."""

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows: list[dict[str, Any]] = []
        jobs: list[dict[str, str]] = []
        summaries: list[Summary | None] = []
        for job_dir in sorted((p for p in sweep_dir.iterdir() if p.is_dir()),
                              key=lambda p: (len(p.name), p.name)):
            summary_csv = job_dir / "summary.csv"
            overrides_yaml = job_dir / ".hydra" / "overrides.yaml"
            if not summary_csv.exists():
                continue
            overrides = OmegaConf.load(overrides_yaml) if overrides_yaml.exists() else []
            label = " ".join(str(o) for o in overrides)
            with open(summary_csv, newline="", encoding="utf-8") as fh:
                for row in csv.DictReader(fh):
                    rows.append({"job": job_dir.name, "overrides": label, **row})
                    jobs.append({"job": job_dir.name, "overrides": label})
                    try:
                        summaries.append(Summary.from_row(row))
                    except (TypeError, ValueError):  # another task's summary (task=pomdp …)
                        summaries.append(None)
        if not rows:
            log.warning("sweep %s: no job wrote a summary", sweep_dir)
            return
        columns = list(dict.fromkeys(key for row in rows for key in row))  # every job's
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(sweep_dir / "sweep_summary.csv", buf.getvalue())
        if all(s is not None for s in summaries):
            table = markdown_table([{**job, **cells}
                                    for job, cells in zip(jobs, summary_rows(summaries))])
        else:  # not the evaluate task's summaries: their own columns, as they are
            table = markdown_table([{c: row.get(c, "") for c in columns} for row in rows])
        atomic_write_text(sweep_dir / "sweep_summary.md", table + "\n")
        log.info("sweep summary of %d jobs: %s\n%s", len(rows), sweep_dir / "sweep_summary.md", table)


class DecisionRecorder:
    """Observer that writes every decision's ``Decision.info`` to ``decisions.jsonl``, one JSON
    object per robot and step (with its trial number), flushed each step. Policies whose
    decisions carry no info (moth) produce no file."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / "decisions.jsonl"
        self._fh: Any = None
        self._trials: np.ndarray = np.zeros(0, dtype=np.int64)

    @hookimpl
    def on_episode_start(self, trial_ids: Sequence[int], state: Any) -> None:
        self._trials = np.asarray(trial_ids)

    @hookimpl
    def on_step_end(self, step: int, observation: Any, decision: Any, command: Any, state: Any) -> None:
        if not decision.info:
            return
        if self._fh is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "a", encoding="utf-8")
        lines = []
        for i, agent in enumerate(observation.agent_ids):
            row = {"trial": int(self._trials[agent]) if agent < len(self._trials) else int(agent),
                   "step": int(step), "action": int(decision.actions[i]),
                   "label": decision.action_set.labels[int(decision.actions[i])],
                   "heading_rad": float(command.heading_rad[i]),
                   "speed_mps": float(command.speed_mps[i])}
            for key, value in decision.info.items():
                row[key] = _jsonable(value[i])
            lines.append(json.dumps(row, ensure_ascii=False))
        self._fh.write("\n".join(lines) + "\n")
        self._fh.flush()

    @hookimpl
    def on_run_end(self, run: Any, results: Any, interrupted: bool) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return value


def read_decisions(run_dir: Path, trial: int | None = None, step: int | None = None) -> list[dict]:
    """The recorded decisions of a run, optionally of one trial and/or step."""
    out = []
    with open(Path(run_dir) / "decisions.jsonl", encoding="utf-8") as fh:
        for line in fh:
            row = json.loads(line)
            if (trial is None or row["trial"] == trial) and (step is None or row["step"] == step):
                out.append(row)
    return out
