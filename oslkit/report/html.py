"""``report.html``: one self-contained file — CSS and JS inline, figures as base64 PNG, the
decision browser's data as embedded JSON; nothing is fetched, so it opens offline from the file.

Every results cell carries its exact numbers as ``data-*`` attributes (``data-successes``,
``data-ci-low``, …) next to the formatted text, so that a program (the browser test) can check
them against the run folders' ``summary.csv``."""

from __future__ import annotations

import base64
import html
from typing import Any, Mapping

from .browser import BROWSER_HTML, BROWSER_JS, decision_data, embed_json
from .claims import MARK
from .markdown import (CLAIMS_INTRO, TRAJECTORY_CAPTION, UNITS_INTRO, group_heading, grouped,
                       limit_notes)
from . import provenance as prov
from .model import DASH, ReportModel, Row, Section, decisions_text, job_label, number_attrs

__all__ = ["render_html"]

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 1.5em auto;
       max-width: 1250px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #ccc; }
h4 { margin: 0.8em 0 0.2em; font-size: 0.95em; }
dl.facts { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; }
dl.facts dt { font-weight: 600; } dl.facts dd { margin: 0; }
.note { background: #fff8e1; border-left: 4px solid #f0b400; padding: 0.5em 0.8em;
        margin: 0.6em 0; }
table { border-collapse: collapse; font-size: 0.86em; margin: 0.6em 0; }
th, td { border: 1px solid #ddd; padding: 0.25em 0.5em; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
td.num { white-space: nowrap; font-variant-numeric: tabular-nums; }
td.paper { background: #f7f7fb; }
tr.outside td.mark { color: #b00020; font-weight: 700; }
tr.group-ours td.label::after { content: " (ours)"; color: #7a5c00; font-size: 0.85em; }
h3.group { font-size: 1em; margin: 1.2em 0 0.2em; color: #7a5c00; }
table.claims td.verdict { white-space: nowrap; font-weight: 700; }
tr.verdict-supported td.verdict { color: #1b7a1b; }
tr.verdict-contradicted td.verdict { color: #b00020; }
tr.verdict-inconclusive td.verdict { color: #8a6d00; }
tr.verdict-not-testable-here td.verdict { color: #666; }
table.claims ul { margin: 0; padding-left: 1.1em; }
tr.nojob td { color: #888; }
tr.pooled td { font-weight: 600; background: #f3f7fb; }
td.made { font-size: 0.85em; color: #555; }
.note.provenance-differs { background: #fdecea; border-left-color: #b00020; }
table.provenance td { font-size: 0.9em; }
.muted { color: #777; font-size: 0.9em; }
figure { margin: 0.8em 0; } figure img { max-width: 100%; height: auto; }
figcaption { font-size: 0.85em; color: #555; }
.browser .controls { display: flex; flex-wrap: wrap; gap: 0.8em; align-items: center;
                     background: #f3f6fa; padding: 0.5em; border-radius: 4px; }
.browser pre { white-space: pre-wrap; background: #fafafa; border: 1px solid #eee; padding: 0.4em;
               margin: 0.2em 0; font-size: 0.85em; }
.browser .action { font-size: 1.1em; font-weight: 600; }
.browser details summary { cursor: pointer; font-family: monospace; }
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _attrs(values: Mapping[str, Any]) -> str:
    return "".join(f' data-{k}="{_e(repr(v) if isinstance(v, float) else v)}"'
                   for k, v in values.items())


def _img(png: bytes, alt: str) -> str:
    return (f'<img alt="{_e(alt)}" src="data:image/png;base64,'
            f'{base64.b64encode(png).decode("ascii")}">')


def _td(cls: str, text: str, data: Mapping[str, Any] | None = None) -> str:
    return f'<td class="{cls}"{_attrs(data or {})}>{_e(text)}</td>'


def _row_html(section: Section, row: Row) -> str:
    ours, theirs = row.ours(), row.theirs()
    job, paper = row.job, row.paper
    cls = (["outside"] if row.outside else []) + ([] if row.has_results else ["nojob"])
    cls.append(f"group-{row.group}")
    attrs = f' data-group="{_e(row.group)}"'
    if job is not None:
        attrs += f' data-job="{_e(job.name)}" data-status="{_e(job.status)}"'
    if row.pooled is not None:
        cls.append("pooled")
        attrs += f' data-pooled="{_e(" ".join(j.name for j in row.pooled.jobs))}"'
    if row.config is not None:
        attrs += (f' data-table="{row.config.table}" data-row="{_e(row.label)}"'
                  f' data-row-id="{_e(row.config.id)}"')
    num = number_attrs(row.summary) if row.summary is not None and row.has_results else {}

    def pick(*keys: str, names: tuple[str, ...] = ()) -> dict[str, Any]:
        return {n: num[k] for n, k in zip(names or keys, keys)} if num else {}

    job_cell = DASH
    if row.pooled is not None:
        job_cell = _e(f"{row.pooled.label} ({', '.join(j.name for j in row.pooled.jobs)})")
    if job is not None:
        job_cell = f'<span title="{_e(" ".join(job.overrides))}">{_e(job_label(job))}</span>'
        if job.has_decisions:
            job_cell += f' <a href="#decisions" data-browse="{_e(job.name)}">decisions</a>'
    cells = [_td("label", row.label), f'<td class="job">{job_cell}</td>',
             _td("num sr", ours["sr"], pick("successes", "trials", "sr", "ci-low", "ci-high"))]
    paper_cols = _paper_columns(row.group)
    if paper_cols:
        sr = {}
        if paper is not None:
            sr = {"value": paper.sr}
            if paper.trials:
                sr.update(successes=paper.successes, trials=paper.trials)
        cells += [_td("num paper paper-sr", theirs["sr"], sr), _td("mark", row.mark())]
    cells.append(_td("num td", ours["td"], pick("td", "td-sd", names=("mean", "sd"))))
    if paper_cols:
        cells.append(_td("num paper paper-td", theirs["td"],
                         {"value": paper.td_m} if paper is not None else {}))
    cells.append(_td("num st", ours["st"], pick("st", "st-sd", names=("mean", "sd"))))
    if paper_cols:
        cells.append(_td("num paper paper-st", theirs["st"],
                         {"value": paper.st_s} if paper is not None else {}))
    if row.group != "other":
        cells.append(_td("ran", row.ran_with()))
    cells.append(_td("notes", row.notes()))
    cells.append(_td("made", row.made_with(section.differing), _made_attrs(row)))
    return f'<tr class="{" ".join(cls)}"{attrs}>' + "".join(cells) + "</tr>"


def _paper_columns(group: str) -> bool:
    return group in ("paper", "robot")


def _made_attrs(row: Row) -> dict[str, Any]:
    """The row's provenance as data attributes (oslkit version, full commit, dirty), for a
    program reading the page; none for a row without a job or one not recorded."""
    record = row.job.provenance if row.job is not None else None
    if record is None:
        return {"provenance": "not recorded"} if row.job is not None else {}
    git = record.get("git") if isinstance(record.get("git"), dict) else {}
    return {"oslkit": record.get("oslkit") or "", "commit": git.get("commit") or "",
            "dirty": str(bool(git.get("dirty"))).lower()}


def _table_html(section: Section, group: str, rows: list[Row]) -> str:
    paper_cols = _paper_columns(group)
    head = ["row", "job", "SR [95% CI]"]
    if paper_cols:
        head += ["paper SR", "paper SR in our CI"]
    head += ["TD (m)"] + (["paper TD (m)"] if paper_cols else []) + ["ST (s)"]
    head += (["paper ST (s)"] if paper_cols else [])
    head += (["ran with"] if group != "other" else []) + ["notes", "made with"]
    return (f'<table class="results" data-section="{_e(section.key)}" data-group="{_e(group)}">'
            "<thead><tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr></thead><tbody>"
            + "".join(_row_html(section, r) for r in rows) + "</tbody></table>")


def _section_html(section: Section, figures: Mapping[str, bytes], n_trials: int) -> str:
    parts = [f'<section id="{_e(section.key)}" class="results-section">',
             f"<h2>{_e(section.title)}</h2>"]
    if section.note:
        parts.append(f'<p class="muted">{_e(section.note)}</p>')
    for group, rows in grouped(section):
        heading = group_heading(section, group)
        if heading:
            parts.append(f'<h3 class="group" data-group="{_e(group)}">{_e(heading)}</h3>')
        parts.append(_table_html(section, group, rows))
    for note in section.provenance_notes:
        differs = " ".join(section.differing)
        parts.append(f'<p class="note provenance-differs" data-differs="{_e(differs)}">'
                     f"⚠ {_e(note)}</p>")
    if section.key in figures:
        image = _img(figures[section.key], "trajectories: " + section.title)
        caption = _e(TRAJECTORY_CAPTION.format(n=n_trials))
        parts.append(f'<figure class="trajectories">{image}<figcaption>{caption}</figcaption>'
                     "</figure>")
    parts.append("</section>")
    return "\n".join(parts)


def _claims_html(model: ReportModel) -> str:
    rows = []
    for paper, result in model.claims:
        checks = "".join(
            f'<li data-verdict="{_e(c.verdict)}">{_e(MARK[c.verdict])} <b>{_e(c.verdict)}</b>: '
            f"{_e(c.statement)}" + (f" ({_e(c.numbers)})" if c.numbers else "")
            + (f' <span class="muted">(the paper\'s own trials: '
                               f"{_e(c.paper_verdict)})</span>" if c.paper_verdict else "")
            + "</li>" for c in result.checks)
        if result.reasons:
            checks += ('<li class="why">not testable here: '
                       + _e("; ".join(result.reasons)) + "</li>")
        caveats = "".join(f'<p class="muted">{_e(c)}</p>' for c in result.caveats)
        cls = result.verdict.replace(" ", "-")
        rows.append(f'<tr class="verdict-{_e(cls)}" data-claim="{_e(result.claim.id)}" '
                    f'data-verdict="{_e(result.verdict)}"><td class="claim">'
                    f"{_e(result.claim.claim)}</td><td>"
                    f"{_e(', '.join(map(str, result.claim.tables)))}</td>"
                    f'<td class="verdict">{_e(MARK[result.verdict])} {_e(result.verdict)}</td>'
                    f"<td><ul>{checks}</ul>{caveats}</td></tr>")
    return ('<section id="claims"><h2>The paper\'s claims</h2>'
            f'<p class="muted">{_e(CLAIMS_INTRO.replace("*", ""))}</p><table class="claims">'
            "<thead><tr>"
            "<th>claim</th><th>tables</th><th>verdict</th><th>checks</th></tr></thead><tbody>"
            + "".join(rows) + "</tbody></table></section>")


def _units_html(model: ReportModel) -> str:
    rows = []
    for u in model.units:
        data = {"table": u.table, "row": u.label}
        if u.paper_speed_mps is not None:
            data["paper-speed"] = u.paper_speed_mps
        if u.paper_limit_s is not None:
            data["paper-limit"] = u.paper_limit_s
        rows.append(f"<tr{_attrs(data)}><td>{u.table}</td><td>{_e(u.label)}</td>"
                    f"<td>{_e(u.ran_with)}</td><td>{_e(u.our_speed or DASH)}</td>"
                    f"<td>{_e(u.paper_speed or DASH)}</td>"
                    f"<td>{_e(f'{u.paper_limit_s:g} s' if u.paper_limit_s else 'not implied')}"
                    "</td></tr>")
    notes = "".join(f"<li>{_e(n)}</li>" for n in limit_notes(model))
    return ('<section id="units"><h2>Speed, time step and time limit</h2>'
            f'<p class="muted">{_e(UNITS_INTRO)}</p><table class="units"><thead><tr>'
            "<th>table</th><th>row</th><th>ran with</th><th>our average speed (TD / ST)</th>"
            "<th>paper's average speed (TD / ST)</th><th>paper's time limit</th></tr></thead>"
            "<tbody>" + "".join(rows) + f"</tbody></table><ul>{notes}</ul></section>")


def render_html(model: ReportModel, figures: Mapping[str, bytes], n_trials: int) -> str:
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>{_e(model.title)}</title><style>{CSS}</style></head><body>",
             f"<h1>{_e(model.title)}</h1>"]
    if model.claims:
        parts.append(_claims_html(model))
    parts.append('<section id="header"><h2>What was run</h2><dl class="facts">')
    for key, value in model.facts.items:
        parts.append(f"<dt>{_e(key)}</dt><dd>{_e(value)}</dd>")
    parts.append("</dl>")
    for note in model.facts.notes:
        parts.append(f'<p class="note">{_e(note)}</p>')
    parts.append("</section>")
    if model.units:
        parts.append(_units_html(model))
    if "success" in figures:
        parts.append('<section id="success-rates"><h2>Success rates</h2><figure>'
                     + _img(figures["success"], "success rates with 95 % Wilson intervals")
                     + "<figcaption>Bars: our success rate; whiskers: its 95 % Wilson interval; "
                       "◆: the paper's value.</figcaption></figure>"
                       "</section>")
    for section in model.sections:
        parts.append(_section_html(section, figures, n_trials))
    if not model.sections:
        parts.append("<p>No job here has results yet.</p>")
    jobs = model.decision_jobs
    if jobs:
        data = decision_data([(j, job_label(j)) for j in jobs])
        recorded = _e(decisions_text(jobs, str))
        parts.append('<section id="decisions"><h2>Decisions</h2>'
                     '<p class="muted">Every recorded decision of these jobs, with what their '
                     f"policy reported beside the action — {recorded}: pick a "
                     "job, a trial and a step.</p>" + BROWSER_HTML
                     + '<script type="application/json" id="decision-data">'
                     + embed_json(data) + "</script>"
                     + f"<script>{BROWSER_JS}</script></section>")
    parts.append('<section id="jobs"><h2>Jobs</h2><table class="jobs"><thead><tr><th>job</th>'
                 "<th>experiment</th><th>overrides</th><th>status</th><th>numbers from</th>"
                 "</tr></thead><tbody>")
    for j in model.collection.jobs:
        parts.append(f'<tr data-job="{_e(j.name)}" data-status="{_e(j.status)}">'
                     f"<td>{_e(j.name)}</td><td>{_e(j.experiment or DASH)}</td>"
                     f"<td>{_e(' '.join(j.overrides) or DASH)}</td>"
                     f"<td>{_e(j.status_text)}</td><td>{_e(j.source or DASH)}</td></tr>")
    parts.append("</tbody></table></section>")
    parts.append(_provenance_html(model))
    parts.append("</body></html>")
    return "\n".join(parts)



def _provenance_html(model: ReportModel) -> str:
    """Every job's full provenance: versions, commit, packages, machine, LLM, command."""
    head = ["job", *prov.details(None)]
    rows = []
    for j in model.collection.jobs:
        cells = prov.details(j.provenance)
        recorded = "true" if j.provenance is not None else "false"
        rows.append(f'<tr data-job="{_e(j.name)}" data-recorded="{recorded}">'
                    f"<td>{_e(j.name)}</td>"
                    + "".join(f"<td>{_e(v or DASH)}</td>" for v in cells.values()) + "</tr>")
    return ('<section id="provenance"><h2>Provenance</h2><p class="muted">What made each job, '
            "from its provenance.json (written as the job started; &quot;not recorded&quot;: a "
            'folder from before oslkit wrote it).</p><table class="provenance"><thead><tr>'
            + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr></thead><tbody>"
            + "".join(rows) + "</tbody></table></section>")
