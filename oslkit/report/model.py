"""What the report says, independent of how it is drawn: the sections (one per paper table with
our jobs beside the published rows, and "Other runs"), the cells of every row, and the header's
facts (what was run, when, with which version and model), and what made each row (its job's
``provenance.json``: :mod:`oslkit.report.provenance`)."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from .. import __version__
from ..metrics import Summary, summarize, summary_cells
from . import provenance as prov
from .collect import Collection, Job, file_times, natural, read_trials
from .paper import PaperRow, PaperTables

__all__ = ["Facts", "Pooled", "ReportModel", "Row", "Section", "build_model", "decisions_text",
           "llm_description", "pool_seeds"]

#: the mark in a row where the paper's SR lies outside our 95 % interval
OUTSIDE = "✗ outside"
INSIDE = "✓ inside"
DASH = "—"

SMOLLM2_NOTE = (
    "Rows run with the offline bundled model (SmolLM2-135M-Instruct, `llm_backend=smollm2` or "
    "`smollm2_server`) test the pipeline — scenario encoding, retrieval of experiences, prompts, "
    "answer parsing, fallbacks, the loop — not the paper's LLM results: it is a 135M-parameter "
    "model whose decisions are close to chance, while the paper used a large hosted LLM. Such a "
    "row can show that the experiment runs end to end, how often replies could not be read "
    "(fallback decisions) and what the memory retrieves; it cannot confirm or refute the "
    "paper's success rates, distances or times for the LLM policy. For those, rerun the rows "
    "with a real model: `llm_backend=litellm llm_backend.model=…`. The moth and DQN rows do not "
    "depend on the LLM and compare with the paper as they are.")
SCRIPTED_NOTE = (
    "Rows run with `llm_backend=scripted` answer by a fixed rule (a test backend): they check the "
    "LLM pipeline and this report, not any model.")


@dataclass
class Pooled:
    """Jobs of one row that differ in their seed alone (``seed=0,1,2``), their trials taken
    together: the row's estimate from all of them, with the narrower interval."""

    jobs: list[Job]
    summary: Summary

    @property
    def label(self) -> str:
        seeds = ", ".join(str(j.value("seed", "?")) for j in self.jobs)
        return f"pooled: {len(self.jobs)} jobs, seeds {seeds}"

    @property
    def incomplete(self) -> list[Job]:
        return [j for j in self.jobs if j.status != "complete"]


def pool_seeds(jobs: list[Job]) -> list[Pooled]:
    """One :class:`Pooled` per group of two or more of ``jobs`` that ran the same experiment
    with the same overrides but for ``seed=…``; their trials are read back from ``trials.csv``
    (a group where one job has none is not pooled)."""
    groups: dict[tuple, list[Job]] = {}
    for job in jobs:
        if not job.has_results:
            continue
        rest = tuple(sorted(o for o in job.label_overrides if not o.startswith("seed=")))
        groups.setdefault((job.experiment, rest), []).append(job)
    out = []
    for (experiment, _), members in groups.items():
        if len(members) < 2 or len({str(j.value("seed")) for j in members}) < len(members):
            continue
        try:
            results = [r for j in members for r in read_trials(j.path / "trials.csv")]
        except OSError:
            continue
        out.append(Pooled(members, summarize(results, experiment)))
    return out


@dataclass
class Row:
    """One line of a results table: a published row and/or one of our jobs (or several jobs'
    trials pooled)."""

    paper: PaperRow | None
    job: Job | None
    pooled: Pooled | None = None

    @property
    def label(self) -> str:
        return self.paper.label if self.paper else (self.job.experiment if self.job else "")

    @property
    def summary(self) -> Summary | None:
        if self.pooled is not None:
            return self.pooled.summary
        return self.job.summary if self.job is not None else None

    @property
    def has_results(self) -> bool:
        return self.pooled is not None or (self.job is not None and self.job.has_results)

    def ours(self) -> dict[str, str]:
        """Our SR [95 % CI], TD ± sd, ST ± sd (oslkit.metrics' formatting), or why there are
        none."""
        s = self.summary
        if s is None or not self.has_results:
            why = self.job.status_text if self.job is not None else "not in this folder"
            return {"sr": why, "td": DASH, "st": DASH}
        cells = summary_cells(s)
        return {"sr": cells["success rate [95% CI]"], "td": cells["travel distance (m)"],
                "st": cells["search time (s)"]}

    def theirs(self) -> dict[str, str]:
        p = self.paper
        if p is None:
            return {"sr": "", "td": "", "st": ""}
        sr = DASH
        if p.sr is not None:
            sr = f"{p.sr:.2f}"
            if p.paper_trials:
                sr = f"{round(p.sr * p.paper_trials)}/{p.paper_trials} = {sr}"
        return {"sr": sr, "td": _spread(p.td_m, p.td_sd_m, ".2f"),
                "st": _spread(p.st_s, p.st_sd_s, ".1f")}

    def mark(self) -> str:
        """Whether the paper's SR lies in our 95 % Wilson interval."""
        s = self.summary
        if self.paper is None or s is None or not self.has_results:
            return DASH
        outside = self.paper.outside(s.success_ci_low, s.success_ci_high)
        return DASH if outside is None else (OUTSIDE if outside else INSIDE)

    @property
    def outside(self) -> bool:
        return self.mark() == OUTSIDE

    def made_with(self, also: tuple[str, ...] = ()) -> str:
        """What made the row, in one line (:func:`oslkit.report.provenance.compact`), with the
        values of ``also`` (what differs between the table's rows); empty without a job."""
        if self.pooled is not None:
            lines = {prov.compact(j.provenance, also) for j in self.pooled.jobs}
            return lines.pop() if len(lines) == 1 else "mixed: see the jobs' rows"
        return prov.compact(self.job.provenance, also) if self.job is not None else ""

    def notes(self) -> str:
        notes = []
        if self.pooled is not None:
            if self.pooled.incomplete:
                notes.append("with the finished trials of incomplete "
                             + ", ".join(j.name for j in self.pooled.incomplete))
            s = self.pooled.summary
            if s.fallback_decisions is not None and s.decisions:
                notes.append(f"fallback {s.fallback_decisions}/{s.decisions} = "
                             f"{s.fallback_share:.0%}")
        if self.job is not None:
            if self.job.status == "incomplete":
                notes.append(self.job.status_text)
            if self.job.source == "trials.csv":
                notes.append("from trials.csv")
            s = self.job.summary
            if s is not None and s.fallback_decisions is not None and s.decisions:
                notes.append(f"fallback {s.fallback_decisions}/{s.decisions} = "
                             f"{s.fallback_share:.0%}")
            if s is not None and s.aborted:
                notes.append(f"{s.aborted} aborted")
        return "; ".join(notes)


def _spread(mean: float | None, sd: float | None, fmt: str) -> str:
    if mean is None:
        return DASH
    return f"{mean:{fmt}}" + (f" ± {sd:{fmt}}" if sd is not None else "")


@dataclass
class Section:
    key: str  # "table-2", …, "other"
    title: str
    rows: list[Row]
    note: str = ""
    #: sentences saying what the rows were made with differently (versions, commit, packages,
    #: LLM model or dtype), and which rows say nothing of it
    provenance_notes: list[str] = field(default_factory=list)
    #: the keys of what differs (shown in every row's "made with")
    differing: tuple[str, ...] = ()

    def compare_provenance(self) -> None:
        """Fill :attr:`provenance_notes` and :attr:`differing` from the rows' jobs."""
        # in folder order (job 1 before job 2), not the table's row order
        ordered = sorted(self.jobs, key=lambda j: natural(j.path))
        pairs = [(j.name, j.provenance) for j in ordered]
        self.provenance_notes = prov.difference_notes(pairs)
        self.differing = tuple(d.key for d in prov.differences(pairs))

    @property
    def jobs(self) -> list[Job]:
        seen: dict[str, Job] = {}
        for r in self.rows:
            if r.job is not None:
                seen.setdefault(r.job.name, r.job)
        return list(seen.values())


@dataclass
class Facts:
    """The header: what was run, when, with what."""

    items: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


@dataclass
class ReportModel:
    title: str
    collection: Collection
    paper: PaperTables
    sections: list[Section]
    facts: Facts

    @property
    def decision_jobs(self) -> list[Job]:
        return [j for j in self.collection.jobs if j.has_decisions]


#: overrides beyond this length are cut in table labels (the Jobs table lists them all)
LABEL_OVERRIDES_CHARS = 60


def job_label(job: Job) -> str:
    """``2: flipped_3shot (llm_backend=scripted …)``: the job, its experiment and what it
    overrides (cut short; output, hydra and cache_dir settings left out)."""
    extra = " ".join(job.label_overrides)
    if len(extra) > LABEL_OVERRIDES_CHARS:
        extra = extra[:LABEL_OVERRIDES_CHARS - 1].rstrip() + "…"
    return f"{job.name}: {job.experiment or DASH}" + (f" ({extra})" if extra else "")


def build_model(collection: Collection, paper: PaperTables,
                title: str | None = None) -> ReportModel:
    sections: list[Section] = []
    matched: set[str] = set()
    for table in paper.tables:
        rows: list[Row] = []
        any_job = False
        for prow in table.rows:
            jobs = [j for j in collection.jobs if prow.matches(j)]
            any_job |= bool(jobs)
            matched.update(j.name for j in jobs)
            if jobs:
                rows.extend(Row(prow, j) for j in jobs)
                rows.extend(Row(prow, None, p) for p in pool_seeds(jobs))
            else:
                rows.append(Row(prow, None))
        if any_job:
            sections.append(Section(f"table-{table.table}", f"Table {table.table}: {table.title}",
                                    rows, table.note))
    other = [Row(None, j) for j in collection.jobs
             if j.name not in matched and j.config and j.status != "unreadable"]
    if other:
        sections.append(Section("other", "Other runs (no row of the paper's tables)", other))
    for section in sections:
        section.compare_provenance()
    default = ("oslkit report: " + collection.folder.resolve().name)
    return ReportModel(title or default, collection, paper, sections, _facts(collection, paper))


def llm_description(job: Job) -> str | None:
    """The LLM a job used, in words (with the dtype it ran in, where its provenance.json
    says); None for a policy without one."""
    words = _llm_words(job)
    dtype = prov.llm_dtype(job.provenance) if job.provenance is not None else None
    return f"{words}, {dtype}" if words and dtype else words


def _llm_words(job: Job) -> str | None:
    backend = job.value("llm_backend.name")
    if backend in (None, "none"):
        return None
    if backend in ("smollm2", "smollm2_server"):
        path = job.value("llm_backend.model_path")
        return f"{backend} ({path or 'SmolLM2-135M-Instruct, bundled offline model'})"
    if backend == "scripted":
        return f"scripted (test backend, mode {job.value('llm_backend.mode', '?')})"
    model = job.value("llm_backend.model")
    return f"{backend}" + (f": {model}" if model else "")


def _when(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(t))


def _facts(collection: Collection, paper: PaperTables) -> Facts:
    jobs = collection.jobs
    with_config = [j for j in jobs if j.config]
    facts = Facts()
    counts = collection.counts()
    what = ("one run" if collection.kind == "run"
            else f"a sweep of {len(jobs)} jobs (" + ", ".join(
                f"{n} {status}" for status, n in sorted(counts.items())) + ")")
    facts.items.append(("folder", f"{collection.folder.resolve()} — {what}"))
    experiments = sorted({j.experiment for j in with_config if j.experiment})
    facts.items.append(("experiments", ", ".join(experiments) or DASH))
    trials = sorted({j.expected_trials for j in with_config if j.expected_trials is not None})
    facts.items.append(("trials per row (episode.trials)",
                        ", ".join(map(str, trials)) if trials else DASH))
    llms = sorted({d for d in (llm_description(j) for j in with_config) if d})
    facts.items.append(("LLM", "; ".join(llms) if llms else "none (no LLM policy here)"))
    seeds = sorted({str(j.value("seed")) for j in with_config if j.value("seed") is not None})
    plume_seeds = sorted({str(j.value("plume_source.seed")) for j in with_config
                          if j.value("plume_source.seed") is not None})
    facts.items.append(("seeds", f"seed {', '.join(seeds) or DASH}"
                        + (f"; plume_source.seed {', '.join(plume_seeds)}" if plume_seeds else "")))
    first, last = file_times(jobs)
    if first is not None:
        # the times are of the jobs' results files: when each job finished, not when it began
        same = math.isclose(first, last or first, abs_tol=60)
        facts.items.append(("jobs finished", _when(first) if same
                            else f"between {_when(first)} and {_when(last)}"))
    facts.items.append(("oslkit", f"report built with oslkit {__version__} at "
                        f"{_when(time.time())}; " + _made_with(jobs)))
    launched = prov.describe_sweep(collection.provenance)
    if launched:
        facts.items.append(("sweep started by", launched))
    if paper.transcribed:
        facts.items.append(("paper's values", f"from {paper.path}"))
    else:
        facts.notes.append(
            f"The paper's published values are not transcribed yet ({paper.path}: "
            f"\"{paper.source}\"): every paper column shows {DASH} and no row is marked. "
            "Transcribe them into that file (each row's sr, td_m, st_s and source) and rebuild.")
    backends = {j.value("llm_backend.name") for j in with_config}
    if backends & {"smollm2", "smollm2_server"}:
        facts.notes.append(SMOLLM2_NOTE)
    else:
        facts.notes.append("No row here used the offline bundled model. " + SMOLLM2_NOTE)
    if "scripted" in backends:
        facts.notes.append(SCRIPTED_NOTE)
    return facts


def _made_with(jobs: list[Job]) -> str:
    """Which oslkit (version and commit) made the jobs, from their provenance.json."""
    groups: dict[str, list[str]] = {}
    for job in jobs:
        if job.provenance is not None:
            key = (f"oslkit {job.provenance.get('oslkit') or '?'} @ "
                   f"{prov.git_text(job.provenance)}")
            groups.setdefault(key, []).append(job.name)
    unrecorded = [j.name for j in jobs if j.provenance is None]
    if not groups:
        return ("what made the runs is not recorded (their folders hold no provenance.json: "
                "made before oslkit wrote it)")
    if len(groups) == 1 and not unrecorded:
        text = f"runs made with {next(iter(groups))}"
    else:
        text = "runs made with " + "; ".join(
            f"{key} ({'job' if len(names) == 1 else 'jobs'} {', '.join(names)})"
            for key, names in groups.items())
    if unrecorded:
        text += (f"; {prov.NOT_RECORDED} for {'job' if len(unrecorded) == 1 else 'jobs'} "
                 f"{', '.join(unrecorded)} (no provenance.json)")
    return text + " — every job's packages, CPU, LLM and command under \"Provenance\""


#: what every record of decisions.jsonl holds (oslkit.recording.DecisionRecorder); the rest is
#: the policy's own
_DECISION_BASICS = ("trial", "step", "action", "label", "heading_rad", "speed_mps")


def decision_fields(job: Job) -> list[str]:
    """The fields a job's policy recorded with each decision (its first record's keys beyond
    the action and the command): what the decisions section says the job holds."""
    try:
        with open(job.path / "decisions.jsonl", encoding="utf-8") as fh:
            first = json.loads(fh.readline() or "{}")
    except (OSError, ValueError):
        return []
    return [k for k in first if k not in _DECISION_BASICS] if isinstance(first, dict) else []


def decisions_text(jobs: list[Job], code: Callable[[str], str] = lambda n: f"`{n}`") -> str:
    """Which jobs recorded their decisions and what their policy put in each record, grouped by
    policy: ``policy llm (scenario, retrieved, prompt, …): `2`; policy dqn (q_max): `5```
    (``code`` marks up a job's name: Markdown's backticks by default)."""
    groups: dict[tuple[str, tuple[str, ...]], list[str]] = {}
    for job in jobs:
        key = (str(job.value("policy.name") or "?"), tuple(decision_fields(job)))
        groups.setdefault(key, []).append(job.name)
    parts = []
    for (policy, fields), names in groups.items():
        what = ", ".join(fields) if fields else "the action only"
        parts.append(f"policy {policy} ({what}): " + ", ".join(code(n) for n in names))
    return "; ".join(parts)


def number_attrs(s: Summary) -> dict[str, Any]:
    """Exact numbers of a summary for data attributes (checked against summary.csv in tests)."""
    return {"successes": s.successes, "trials": s.trials, "sr": s.success_rate,
            "ci-low": s.success_ci_low, "ci-high": s.success_ci_high,
            "td": s.distance_m_mean, "td-sd": s.distance_m_sd,
            "st": s.time_s_mean, "st-sd": s.time_s_sd}
