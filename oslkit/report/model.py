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
from .claims import ClaimResult, Evidence, judge, llm_evidence
from .paper import Paper, Published, RowConfig, paper_spec_of

__all__ = ["Facts", "Pooled", "ReportModel", "Row", "Section", "build_model", "decisions_text",
           "llm_description", "pool_seeds"]

#: the mark in a row where the paper's SR lies outside our 95 % interval
OUTSIDE = "✗ outside"
INSIDE = "✓ inside"
DASH = "—"
#: our cells of a published row without a job here
NOT_RUN = "not run"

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
    trials pooled), with the row config it runs (None for a job of no row)."""

    paper: Published | None
    job: Job | None
    pooled: Pooled | None = None
    config: RowConfig | None = None
    #: "paper" (a published row), "ours" (a row the paper does not have), "robot" (a row's
    #: job run on the real robot), "other" (a job of no row)
    group: str = "paper"
    #: what the row shares with other rows (the paper repeats a run; one job for several rows)
    shared: str = ""
    #: False: a row that the sweep in this folder did not select (reproduce --rows/--tables)
    selected: bool = True

    @property
    def label(self) -> str:
        if self.config is not None:
            return self.config.label
        if self.paper is not None:
            return self.paper.label
        return self.job.experiment if self.job else ""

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
        none ("not run")."""
        s = self.summary
        if s is None or not self.has_results:
            why = self.job.status_text if self.job is not None else NOT_RUN
            return {"sr": why, "td": DASH, "st": DASH}
        cells = summary_cells(s)
        return {"sr": cells["success rate [95% CI]"], "td": cells["travel distance (m)"],
                "st": cells["search time (s)"]}

    def theirs(self) -> dict[str, str]:
        """The paper's SR (successes/trials where the data gives them), TD and ST as the data
        file holds them."""
        p = self.paper
        if p is None:
            return {"sr": "", "td": "", "st": ""}
        return {"sr": p.sr_text(), "td": f"{p.td_m:g}", "st": f"{p.st_s:g}"}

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

    @property
    def jobs(self) -> list[Job]:
        if self.pooled is not None:
            return list(self.pooled.jobs)
        return [self.job] if self.job is not None else []

    def ran_with(self) -> str:
        """The speed, time step and time limit the row's job ran with (its config.yaml)."""
        texts = {ran_with(j) for j in self.jobs}
        return " | ".join(sorted(texts)) if texts else DASH

    def notes(self) -> str:
        notes = []
        if self.group == "ours" and self.config is not None and self.config.ours:
            notes.append(f"not in the paper: {self.config.ours}")
        if self.shared:
            notes.append(self.shared)
        if not self.has_results and self.job is None and not self.selected:
            notes.append("not selected in this sweep")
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


def ran_with(job: Job) -> str:
    """``v 0.21 m/s adaptive · dt 0.25 s · limit 99 s``, from a job's config (``?``: not
    in it)."""
    def num(key: str) -> str:
        value = job.value(key)
        return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(
            value, bool) else "?"

    rule = str(job.value("motion.speed_rule", "?"))
    speed = f"v {num('motion.speed_mps')} m/s {rule}"
    if rule == "threshold":
        speed += f" ({num('motion.low_speed_mps')} below it)"
    text = f"{speed} · dt {num('dt_s')} s · limit {num('episode.time_limit_s')} s"
    period = job.value("episode.decision_period_steps")
    if isinstance(period, int) and period > 1:
        text += f" · decides every {period} steps"
    return text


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
    #: the paper's table (None for "Other runs") and its paper
    table: Any = None
    paper: Any = None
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
class UnitRow:
    """One row of "Speed, time step and time limit": what our job ran with and what the
    paper's numbers imply."""

    table: int
    label: str
    ran_with: str
    #: our average speed, TD / ST, with the computation ("" without results)
    our_speed: str
    #: the paper's, TD / ST, with the computation
    paper_speed: str
    paper_speed_mps: float | None
    #: the time limit the paper's numbers imply for the table's setup, and how
    paper_limit: str
    paper_limit_s: float | None


@dataclass
class ReportModel:
    title: str
    collection: Collection
    papers: list[Paper]
    sections: list[Section]
    facts: Facts
    claims: list[tuple[Paper, ClaimResult]] = field(default_factory=list)
    units: list[UnitRow] = field(default_factory=list)

    @property
    def decision_jobs(self) -> list[Job]:
        return [j for j in self.collection.jobs if j.has_decisions]

    @property
    def paper(self) -> Paper | None:
        return self.papers[0] if self.papers else None


#: overrides beyond this length are cut in table labels (the Jobs table lists them all)
LABEL_OVERRIDES_CHARS = 60


def job_label(job: Job) -> str:
    """``2: flipped_3shot (llm_backend=scripted …)``: the job, its experiment and what it
    overrides (cut short; output, hydra and cache_dir settings left out)."""
    extra = " ".join(job.label_overrides)
    if len(extra) > LABEL_OVERRIDES_CHARS:
        extra = extra[:LABEL_OVERRIDES_CHARS - 1].rstrip() + "…"
    return f"{job.name}: {job.experiment or DASH}" + (f" ({extra})" if extra else "")


def on_robot(job: Job) -> bool:
    """Whether a job ran on a real robot (``+setup=turtlebot3``: a ROS platform, no simulated
    field) rather than in simulation."""
    platform = str(job.value("platform.name", "sim"))
    return platform != "sim" or bool(job.value("hardware"))


def _jobs_of(paper: Paper, collection: Collection) -> dict[str, list[Job]]:
    """Our jobs by the row whose job they are (the root of its same_job_as chain)."""
    out: dict[str, list[Job]] = {}
    for job in collection.jobs:
        if not job.config or job.status == "unreadable":
            continue
        if paper_spec_of(job) == paper.spec and str(job.value("row.id")) in paper.rows:
            out.setdefault(paper.root(str(job.value("row.id"))), []).append(job)
    return out


def _rows_for(paper: Paper, config: RowConfig, published: Published | None,
              jobs: list[Job], group: str, selected: bool) -> list[Row]:
    shared = ""
    others = [r for r in paper.group(config.id) if r != config.id]
    if config.same_job_as:
        shared = paper.repeat_note(config.id) or ""
    elif others:
        shared = "its job is also " + ", ".join(
            f"Table {paper.rows[r].table}'s \"{paper.rows[r].label}\"" for r in others)
    robot = group == "robot"
    mine = [j for j in jobs if on_robot(j) == robot]
    if not mine:
        return [] if robot else [Row(published, None, config=config, group=group,
                                     shared=shared, selected=selected)]
    rows = [Row(published, j, config=config, group=group, shared=shared) for j in mine]
    rows += [Row(published, None, p, config=config, group=group, shared=shared)
             for p in pool_seeds(mine)]
    return rows


def _selected(collection: Collection) -> set[str] | None:
    """The rows the sweep in the folder was started with (its reproduce.yaml), None where it
    has none."""
    path = collection.folder / "reproduce.yaml"
    if not path.is_file():
        return None
    try:
        import yaml

        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        return {str(r) for r in data.get("rows") or []}
    except (OSError, ValueError, AttributeError):
        return None


def build_model(collection: Collection, papers: list[Paper],
                title: str | None = None) -> ReportModel:
    sections: list[Section] = []
    claimed: list[tuple[Paper, ClaimResult]] = []
    units: list[UnitRow] = []
    matched: set[str] = set()
    selected = _selected(collection)
    for paper in papers:
        jobs = _jobs_of(paper, collection)
        matched.update(j.name for js in jobs.values() for j in js)
        picked = ({paper.root(r) for r in selected if r in paper.rows}
                  if selected is not None else set())
        for table in paper.tables:
            ids = [paper.config_of(p).id for p in table.published] + [
                r.id for r in paper.ours_of(table.number)]
            has_jobs = any(jobs.get(paper.root(i)) for i in ids)
            if not has_jobs and not any(paper.root(i) in picked for i in ids):
                continue
            rows: list[Row] = []
            for p in table.published:
                c = paper.config_of(p)
                rows += _rows_for(paper, c, p, jobs.get(paper.root(c.id), []), "paper",
                                  selected is None or paper.root(c.id) in picked)
            for c in paper.ours_of(table.number):
                rows += _rows_for(paper, c, None, jobs.get(paper.root(c.id), []), "ours",
                                  selected is None or paper.root(c.id) in picked)
            for p in table.published:
                c = paper.config_of(p)
                rows += _rows_for(paper, c, p, jobs.get(paper.root(c.id), []), "robot", True)
            for c in paper.ours_of(table.number):
                rows += _rows_for(paper, c, None, jobs.get(paper.root(c.id), []), "robot", True)
            key = (f"table-{table.number}" if len(papers) == 1
                   else f"{paper.name}-table-{table.number}")
            sections.append(Section(key, table.heading, rows, _table_note(paper, table, rows),
                                    table=table, paper=paper))
            units += _units(paper, table, rows)
        claimed += [(paper, judge(c, _evidence(paper, jobs), paper, _caveats(paper, c)))
                    for c in paper.claims]
    other = [Row(None, j, group="other") for j in collection.jobs
             if j.name not in matched and j.config and j.status != "unreadable"]
    if other:
        sections.append(Section("other", "Other runs (no row of a paper's tables)", other))
    for section in sections:
        section.compare_provenance()
    default = ("oslkit report: " + collection.folder.resolve().name)
    if title is None and len(papers) == 1 and collection.kind == "sweep":
        default = papers[0].title
    return ReportModel(title or default, collection, papers, sections,
                       _facts(collection, papers, sections), claimed, units)


def _table_note(paper: Paper, table: Any, rows: list[Row]) -> str:
    """How many trials each side had (and from which starts), and what the table's data says."""
    ours = sorted({j.expected_trials for r in rows for j in r.jobs
                   if r.group != "robot" and j.expected_trials is not None})
    theirs = sorted({p.trials for p in table.published if p.trials})
    parts = []
    if theirs:
        text = f"the paper: {', '.join(map(str, theirs))} per row"
        if table.paper_starts:
            text += f" ({table.paper_starts})"
        parts.append(text)
    if ours:
        starts = sorted({r.config.starts for r in rows if r.config is not None
                         and r.config.starts})
        text = f"ours: {', '.join(map(str, ours))} per job"
        if starts:
            per = ", ".join(f"{n / starts[0]:g}" for n in ours)
            text += (f" (the {starts[0]} fixed starts in turn: {per} from each)"
                     if all(n % starts[0] == 0 for n in ours) else
                     f" (cycling through the {starts[0]} fixed starts: not all as often)")
        else:
            text += " (random starts)"
        parts.append(text)
    return ("Trials — " + "; ".join(parts) + ".") if parts else ""


def _units(paper: Paper, table: Any, rows: list[Row]) -> list[UnitRow]:
    limit, how = paper.time_limit(table.number)
    out = []
    for r in rows:
        if r.group == "robot" or (r.paper is None and not r.has_results):
            continue
        if r.job is None and r.pooled is None and r.paper is None:
            continue
        s = r.summary if r.has_results else None
        ours = ""
        if s is not None and s.time_s_mean and not math.isnan(s.time_s_mean):
            ours = (f"{s.distance_m_mean:.2f} m / {s.time_s_mean:.1f} s = "
                    f"{s.distance_m_mean / s.time_s_mean:.3f} m/s")
        out.append(UnitRow(
            table.number, r.label + (f" [{r.pooled.label}]" if r.pooled else ""),
            r.ran_with() if r.jobs else NOT_RUN, ours,
            r.paper.speed_text() if r.paper else "",
            r.paper.speed_mps if r.paper else None, how, limit))
    return out


def _evidence(paper: Paper, jobs: dict[str, list[Job]]) -> dict[str, Evidence]:
    """Per row id: our successes and trials (the pooled seeds where there are several), and
    whether they can speak for the paper (an LLM row's model)."""
    out = {}
    for row_id, config in paper.rows.items():
        mine = [j for j in jobs.get(paper.root(row_id), []) if not on_robot(j) and j.has_results]
        label = f"{config.label} (Table {config.table})"
        if not mine:
            out[row_id] = Evidence(row_id, label)
            continue
        pooled = pool_seeds(mine)
        s = pooled[0].summary if pooled else mine[0].summary
        testable, why = True, ""
        if config.kind == "llm":
            verdicts = [llm_evidence(j) for j in (pooled[0].jobs if pooled else mine[:1])]
            bad = [w for ok, w in verdicts if not ok]
            testable, why = (False, bad[0]) if bad else (True, verdicts[0][1])
        out[row_id] = Evidence(row_id, label, s.successes, s.trials, testable, why)
    return out


def _caveats(paper: Paper, claim: Any) -> list[str]:
    out = []
    for number in claim.tables:
        table = next((t for t in paper.tables if t.number == number), None)
        if table is not None and table.robot_heading:
            out.append(f"Table {number} is the paper's real robot; our rows are its simulated "
                       "twin, so a verdict here speaks for the twin")
    return out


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


def _facts(collection: Collection, papers: list[Paper], sections: list[Section]) -> Facts:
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
    facts.items.append(("trials per job (episode.trials)",
                        ", ".join(map(str, trials)) if trials else DASH))
    for paper in papers:
        per_table = []
        for t in paper.tables:
            counts_ = sorted({p.trials for p in t.published if p.trials})
            if counts_ and any(s.table is t for s in sections):
                per_table.append(f"Table {t.number}: {', '.join(map(str, counts_))}")
        if per_table:
            facts.items.append(("the paper's trials per row", "; ".join(per_table)))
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
    for paper in papers:
        facts.items.append(("paper's values", f"{paper.description}: every number in a paper "
                            f"column is read from {paper.data_path} (source: \"{paper.source}\"); "
                            f"its rows are the row configs in {paper.rows_folder}"))
        for note in paper.notes:
            facts.notes.append(f"The paper's data file notes: {note}")
    if not papers:
        facts.notes.append("No job here ran a row of a paper's tables (`+row=…`, "
                           "`python -m oslkit reproduce`): every job is listed under "
                           "\"Other runs\", without a paper column.")
    backends = {j.value("llm_backend.name") for j in with_config}
    if backends & {"smollm2", "smollm2_server"}:
        facts.notes.append(SMOLLM2_NOTE)
    elif any(j.value("llm_backend.name") not in (None, "none") for j in with_config):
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
