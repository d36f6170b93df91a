"""``report.md``: the header, one table per paper table (our rows beside the published ones,
each with what made it, and a warning where the rows were made with different versions),
"Other runs", the job list, what made every job ("Provenance"), and the figures as PNG files
beside it."""

from __future__ import annotations

from typing import Mapping

from ..metrics import markdown_table
from . import provenance as prov
from .model import DASH, ReportModel, Section, decisions_text, job_label

__all__ = ["render_markdown", "TRAJECTORY_CAPTION"]

TRAJECTORY_CAPTION = (
    "The first {n} finished trials of each job (trial numbers, hence starts, are the same in every "
    "job of one seed) over the world's time-averaged concentration map; red segments surge "
    "(action 0), blue ones cast (actions 1 and 2; policies with other action sets: purple); "
    "○ start, ✕ end coloured by outcome (green success, orange timeout, red out of bounds), "
    "★ source, dashed: the success radius.")


def _esc(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def table_rows(section: Section) -> list[dict[str, str]]:
    out = []
    for row in section.rows:
        ours, theirs = row.ours(), row.theirs()
        job = row.job
        cells = {"row": row.label if row.paper else (job.experiment if job else ""),
                 "job": (job_label(job) if job else
                         f"{row.pooled.label} ({', '.join(j.name for j in row.pooled.jobs)})"
                         if row.pooled else DASH),
                 "SR [95% CI]": ours["sr"]}
        if section.key != "other":
            cells["paper SR"] = theirs["sr"]
            cells["paper SR in our CI"] = row.mark()
        cells["TD (m)"] = ours["td"]
        if section.key != "other":
            cells["paper TD (m)"] = theirs["td"]
        cells["ST (s)"] = ours["st"]
        if section.key != "other":
            cells["paper ST (s)"] = theirs["st"]
        cells["notes"] = row.notes()
        cells["made with"] = row.made_with(section.differing)
        out.append({k: _esc(v) for k, v in cells.items()})
    return out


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
    for key, value in model.facts.items:
        lines.append(f"- **{key}**: {value}")
    lines.append("")
    for note in model.facts.notes:
        lines += [f"> {note}", ""]
    if "success" in figures:
        lines += ["## Success rates", "",
                  f"![success rates with 95 % Wilson intervals]({figures['success']})", "",
                  "Bars: our success rate; whiskers: its 95 % Wilson interval; ◆: the paper's "
                  "value (where transcribed).", ""]
    for section in model.sections:
        lines += [f"## {section.title}", ""]
        if section.note:
            lines += [f"*{section.note}*", ""]
        lines += [markdown_table(table_rows(section)), ""]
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
