"""The report of a run or a sweep folder: ``report.md`` and a self-contained ``report.html``.

It opens with the paper's claims, each with a verdict computed from our rows
(:mod:`oslkit.report.claims`); then, per table of the paper (:mod:`oslkit.report.paper`: a
paper is a folder or package with its data file, its row configs and a manifest), our jobs
beside the published rows — SR with its 95 % Wilson interval, TD and ST ± sd, a mark where the
paper's SR lies outside our interval, the speed, time step and time limit each row ran with —
the rows we add apart, the jobs that are no row ("Other runs"), a success-rate chart,
trajectory figures (surge and cast coloured) and, for LLM jobs, a decision browser. Works on an
interrupted sweep (jobs without ``summary.csv`` are summarised from ``trials.csv`` and marked
incomplete; published rows without a job are listed as not run, with the paper's numbers). ::

    from oslkit.report import build_report
    paths = build_report(Path("multirun/2026-12-22/10-00-00"))   # paths.md, paths.html

``python -m oslkit report DIR`` does the same from the command line. Free of Hydra state: it
reads the folders only (and rebuilds each distinct world once for the concentration maps).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import NamedTuple, Sequence

from ..recording import atomic_write_text
from .collect import Collection, Job, ReportError, collect
from .paper import Paper, load_paper, paper_spec_of

__all__ = ["Collection", "Job", "Paper", "ReportError", "ReportPaths", "build_report",
           "collect", "load_paper", "papers_of"]

#: folder (beside report.md) of the PNG figures report.md shows; report.html embeds its own
FIGURES_DIR = "report_files"


#: the report's files are for sharing: readable by all (mkstemp's own mode is 0600)
_MODE = 0o644


class ReportPaths(NamedTuple):
    md: Path
    html: Path


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.chmod(tmp, _MODE)
    os.replace(tmp, path)


def papers_of(collection: Collection, extra: Sequence[str | Path] = ()) -> list[Paper]:
    """The papers whose rows the folder's jobs ran (their config's ``row.paper``) or that its
    ``reproduce.yaml`` names, and ``extra``; each loaded and checked (ReportError)."""
    specs: list[str] = [str(s) for s in extra]
    invocation = collection.folder / "reproduce.yaml"
    if invocation.is_file():
        try:
            import yaml

            named = (yaml.safe_load(invocation.read_text(encoding="utf-8")) or {}).get("paper")
        except (OSError, ValueError, AttributeError):
            named = None
        if named:
            specs.append(str(named))
    specs += [s for s in (paper_spec_of(j) for j in collection.jobs if j.config) if s]
    return [load_paper(spec) for spec in dict.fromkeys(specs)]


def build_report(folder: Path, *, title: str | None = None,
                 paper: str | Path | None = None, trials_per_panel: int = 3,
                 maps: bool = True) -> ReportPaths:
    """Write ``report.md`` (with its figures under ``report_files/``) and ``report.html`` into
    ``folder``, a run folder or a sweep folder; each file is replaced atomically.

    Args:
        folder: a run folder (``summary.csv`` or ``trials.csv`` in it) or a sweep folder.
        title: the report's title (default: from the folder's name).
        paper: a paper (``pkg://package`` or a folder with its ``reproduction.yaml``) to set
            beside the jobs besides those their configs name (``row.paper``).
        trials_per_panel: trials drawn per job in the trajectory figures.
        maps: draw the concentration maps (each distinct world rebuilt once, its map kept in
            the run's cache folder under ``report_maps/``); False: the trajectories over the
            search area only, and no plugin is loaded.

    Raises:
        ReportError: ``folder`` is no folder or holds no run, a paper's data file, manifest
            or row configs are unreadable or do not fit (naming the row), or the report cannot
            be written there.
    """
    from .figures import build_figures
    from .html import render_html
    from .markdown import render_markdown
    from .model import build_model

    folder = Path(folder)
    collection = collect(folder)
    model = build_model(collection, papers_of(collection, [paper] if paper else []), title)

    pngs = build_figures(model, maps=maps, trials_per_panel=trials_per_panel)

    rel: dict[str, str] = {}
    md, page = folder / "report.md", folder / "report.html"
    try:
        for key, png in pngs.items():
            name = "success_rates.png" if key == "success" else f"trajectories_{key}.png"
            _atomic_write_bytes(folder / FIGURES_DIR / name, png)
            rel[key] = f"{FIGURES_DIR}/{name}"
        atomic_write_text(md, render_markdown(model, rel, trials_per_panel))
        atomic_write_text(page, render_html(model, pngs, trials_per_panel))
        for path in (md, page):
            os.chmod(path, _MODE)
    except OSError as exc:
        raise ReportError(f"cannot write the report into {folder}: "
                          f"{exc.strerror or exc}") from exc
    return ReportPaths(md, page)
