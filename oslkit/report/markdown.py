"""``report.md``: the header, one table per paper table (our rows beside the published ones,
each with what made it, and a warning where the rows were made with different versions),
"Other runs", the job list, what made every job ("Provenance"), and the figures as PNG files
beside it."""

from __future__ import annotations

from typing import Any, Mapping

from ..metrics import markdown_table
from . import provenance as prov
from .claims import MARK
from .model import DASH, ReportModel, Row, Section, decisions_text, job_label

__all__ = ["render_markdown", "TRAJECTORY_CAPTION"]

TRAJECTORY_CAPTION = (
    "The first {n} finished trials of each job (trial numbers, hence starts, are the same in every "
    "job of one seed) over the world's time-averaged concentration map; red segments surge "
    "(action 0), blue ones cast (actions 1 and 2; policies with other action sets: purple); "
    "○ start, ✕ end coloured by outcome (green success, orange timeout, red out of bounds), "
    "★ source, dashed: the success radius.")


def _esc(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


GROUPS = ("paper", "ours", "robot", "other")


def group_heading(section: Section, group: str) -> str | None:
    """The sub-heading of a group of a section's rows (None: the section's own rows)."""
    table = section.table
    if table is None or group == "paper":
        return None
    if group == "ours":
        return table.ours_heading
    return table.robot_heading or "On a real robot (+setup=turtlebot3)"


def grouped(section: Section) -> list[tuple[str, list[Row]]]:
    """The section's rows by group, in the order paper, ours, robot (empty groups left out)."""
    return [(g, [r for r in section.rows if r.group == g]) for g in GROUPS
            if any(r.group == g for r in section.rows)]


def table_rows(section: Section, rows: list[Row] | None = None) -> list[dict[str, str]]:
    out = []
    for row in section.rows if rows is None else rows:
        ours, theirs = row.ours(), row.theirs()
        job = row.job
        paper_cols = row.group in ("paper", "robot")
        cells = {"row": row.label,
                 "job": (job_label(job) if job else
                         f"{row.pooled.label} ({', '.join(j.name for j in row.pooled.jobs)})"
                         if row.pooled else DASH),
                 "SR [95% CI]": ours["sr"]}
        if paper_cols:
            cells["paper SR"] = theirs["sr"]
            cells["paper SR in our CI"] = row.mark()
        cells["TD (m)"] = ours["td"]
        if paper_cols:
            cells["paper TD (m)"] = theirs["td"]
        cells["ST (s)"] = ours["st"]
        if paper_cols:
            cells["paper ST (s)"] = theirs["st"]
        if row.group != "other":
            cells["ran with"] = row.ran_with()
        cells["notes"] = row.notes()
        cells["made with"] = row.made_with(section.differing)
        out.append({k: _esc(v) for k, v in cells.items()})
    return out


CLAIMS_INTRO = (
    "Each claim of the paper, checked on our rows. A check is *supported* where our 95 % "
    "intervals agree with it (a success rate higher than another's: the interval of the "
    "difference lies above 0; the paper's rate: inside our Wilson interval), *contradicted* "
    "where they exclude it, *inconclusive* where our trials are too few to tell, and *not "
    "testable here* where a row has no results or is an LLM row run with a model that cannot "
    "speak for the paper's (read from its provenance.json). A claim takes the verdict of its "
    "checks: not testable if one is, else contradicted if one is, else supported if all are. "
    "\"The paper's own trials\": the same rule on the paper's numbers. The rule: "
    "docs/reproduce.md, \"The claims\".")


def check_text(c: Any) -> str:
    """One check, as the claims table shows it: its mark, what it checks, its numbers."""
    text = f"{MARK[c.verdict]} {c.statement}"
    if c.numbers:
        text += f" ({c.numbers})"
    return text


def claim_rows(model: ReportModel) -> list[dict[str, str]]:
    out = []
    for paper, result in model.claims:
        own = "; ".join(dict.fromkeys(c.paper_verdict for c in result.checks if c.paper_verdict))
        why = " — ".join(x for x in ("; ".join(result.reasons), "; ".join(result.caveats)) if x)
        out.append({"claim": _esc(result.claim.claim),
                    "tables": _esc(", ".join(map(str, result.claim.tables))),
                    "verdict": _esc(f"{MARK[result.verdict]} {result.verdict}"),
                    "checks": _esc(" · ".join(check_text(c) for c in result.checks)),
                    "why not testable; caveats": _esc(why or DASH),
                    "the paper's own trials": _esc(own or DASH)})
    return out


UNITS_INTRO = (
    "What each row ran with (its config.yaml: the speed rule and base speed v, the time step "
    "dt, the time limit) beside what the paper's numbers imply: its average speed is its "
    "travel distance over its search time, as is ours; its time limit is the search time of "
    "the rows that failed every trial. The paper states neither, nor a time step. Why the "
    "simulation rows run at v 0.21 m/s, dt 0.25 s, limit 99 s: docs/reproduce.md, \"Speed, "
    "time step and time limit\".")


def units_rows(model: ReportModel) -> list[dict[str, str]]:
    return [{"table": str(u.table), "row": _esc(u.label), "ran with": _esc(u.ran_with),
             "our average speed (TD / ST)": _esc(u.our_speed or DASH),
             "paper's average speed (TD / ST)": _esc(u.paper_speed or DASH),
             "paper's time limit": _esc(f"{u.paper_limit_s:g} s" if u.paper_limit_s
                                        else "not implied")}
            for u in model.units]


def limit_notes(model: ReportModel) -> list[str]:
    """How each table's implied time limit comes from the paper's numbers: once per text, with
    the tables it is for."""
    seen: dict[str, list[int]] = {}
    for u in model.units:
        tables = seen.setdefault(u.paper_limit, [])
        if u.table not in tables:
            tables.append(u.table)
    return [f"{'Table' if len(t) == 1 else 'Tables'} {', '.join(map(str, t))}: {how}"
            for how, t in seen.items()]


def jobs_rows(model: ReportModel) -> list[dict[str, str]]:
    return [{"job": _esc(j.name), "experiment": _esc(j.experiment or DASH),
             "overrides": _esc(" ".join(j.overrides) or DASH), "status": _esc(j.status_text),
             "numbers from": _esc(j.source or DASH)} for j in model.collection.jobs]


def provenance_rows(model: ReportModel) -> list[dict[str, str]]:
    """Every job's full provenance (``not recorded`` for a folder without provenance.json)."""
    return [{"job": _esc(j.name), **{k: _esc(v or DASH) for k, v in prov.details(
        j.provenance).items()}} for j in model.collection.jobs]


def render_markdown(model: ReportModel, figures: Mapping[str, str], n_trials: int) -> str:
    """``figures``: section key (and "success") → the PNG's path relative to the report."""
    lines = [f"# {model.title}", ""]
    if model.claims:
        lines += ["## The paper's claims", "", CLAIMS_INTRO, "",
                  markdown_table(claim_rows(model)), ""]
    lines += ["## What was run", ""]
    for key, value in model.facts.items:
        lines.append(f"- **{key}**: {value}")
    lines.append("")
    for note in model.facts.notes:
        lines += [f"> {note}", ""]
    if model.units:
        lines += ["## Speed, time step and time limit", "", UNITS_INTRO, "",
                  markdown_table(units_rows(model)), ""]
        lines += [f"- {_esc(n)}" for n in limit_notes(model)] + [""]
    if "success" in figures:
        lines += ["## Success rates", "",
                  f"![success rates with 95 % Wilson intervals]({figures['success']})", "",
                  "Bars: our success rate; whiskers: its 95 % Wilson interval; ◆: the paper's "
                  "value.", ""]
    for section in model.sections:
        lines += [f"## {section.title}", ""]
        if section.note:
            lines += [f"*{section.note}*", ""]
        for group, rows in grouped(section):
            heading = group_heading(section, group)
            if heading:
                lines += [f"### {heading}", ""]
            lines += [markdown_table(table_rows(section, rows)), ""]
        for note in section.provenance_notes:
            lines += [f"> ⚠ {note}", ""]
        if section.key in figures:
            lines += [f"![trajectories: {section.title}]({figures[section.key]})", "",
                      TRAJECTORY_CAPTION.format(n=n_trials), ""]
    if not model.sections:
        lines += ["No job here has results yet.", ""]
    if model.decision_jobs:
        lines += ["## Decisions", "",
                  "These jobs recorded every decision in `decisions.jsonl`, with what their "
                  "policy reported beside the action: " + decisions_text(model.decision_jobs)
                  + ". Browse them in `report.html` (pick a trial and a step), or print one with "
                    "`python -m oslkit decision <job folder> --trial 0 --step 5`.", ""]
    lines += ["## Jobs", "", markdown_table(jobs_rows(model)), ""]
    lines += ["## Provenance", "",
              "What made each job, from its `provenance.json` (written as the job started; "
              "\"not recorded\": a folder from before oslkit wrote it).", "",
              markdown_table(provenance_rows(model)), ""]
    return "\n".join(lines)
