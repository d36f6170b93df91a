"""Reproduce a paper's tables: its rows (Hydra's ``row`` group: ``+row=<id>``) as Hydra
multiruns into one folder, and the report of that folder at the end, beside the paper's
numbers, with its claims checked (:mod:`oslkit.report`).

The machinery is general; a paper brings its data (:mod:`oslkit.report.paper`: a folder or
package with ``reproduction.yaml``, the data file and the row configs) and calls :func:`main`
with it (``paper=…``; a plugin's command would). The default is the seed paper
(:mod:`oslkit.seed_paper`, its rows in ``conf/row``): ``python -m oslkit reproduce`` runs

    python -m oslkit --multirun +row=t2_original_0shot,t2_original_3shot,… \\
        hydra.sweep.dir=reproduce/<time> hydra.sweep.subdir='${row.id}_s${seed}'

so any override a run takes (``llm_backend=litellm llm_backend.model=…``, ``seed=0,1,2`` as a
sweep, ``hydra/launcher=joblib``) goes through as it is, those of the LLM's own groups
(``llm_backend``, ``retriever``, ``encoder``) to the LLM rows only: the LLM rows and the others
run as separate multiruns into the same folder (and rows of different trial counts too).
Rows that share a job (``row.same_job_as``: the paper printed one run in two tables) run once.
Each job writes into ``<sweep>/<row id>_s<seed>/``. ``--resume DIR`` runs the same sweep again
into ``DIR``: a job whose folder holds its finished run exits at once
(``output.skip_complete``), a stopped one runs again after its folder (what it finished) is
moved to ``<sweep>/.stopped/<job>.<n>``, and LLM replies already paid for come back from the
response cache.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import logging
import shlex
import shutil
import sys
from pathlib import Path
from typing import Sequence

from omegaconf import OmegaConf

from .report.collect import ReportError
from .report.paper import Paper, RowConfig, load_paper
from .seed_paper import PAPER as SEED_PAPER

__all__ = ["complete", "llm_only", "main", "rows", "select", "sweeps"]

log = logging.getLogger("oslkit.reproduce")

#: where the job folders of a sweep are named: one per row and seed
SUBDIR = "${row.id}_s${seed}"


def rows(paper: Paper | str | None = None) -> list[RowConfig]:
    """Every row config of a paper (default: the seed paper), in the paper's order (per table
    its published rows as printed, then ours)."""
    paper = paper if isinstance(paper, Paper) else load_paper(paper or SEED_PAPER)
    return [paper.rows[i] for i in paper.ordered()]


class UsageError(Exception):
    """A wrong option of the command (exit status 2, one line)."""


def select(all_rows: Sequence[RowConfig], tables: str | None, ids: str | None
           ) -> list[RowConfig]:
    """The rows of ``tables`` ("2,4") and/or with ``ids`` ("t4_moth,t5_moth"); all if neither."""
    chosen = list(all_rows)
    if tables:
        try:
            wanted = {int(t) for t in tables.split(",") if t.strip()}
        except ValueError:
            raise UsageError(f"--tables takes table numbers separated by commas (e.g. 2,4); "
                             f"got {tables!r}") from None
        known = {r.table for r in all_rows}
        if wanted - known:
            raise UsageError(f"--tables: no table {', '.join(map(str, sorted(wanted - known)))}; "
                             f"the tables are {', '.join(map(str, sorted(known)))}")
        chosen = [r for r in chosen if r.table in wanted]
    if ids:
        wanted_ids = [i.strip() for i in ids.split(",") if i.strip()]
        by_id = {r.id: r for r in all_rows}
        unknown = [i for i in wanted_ids if i not in by_id]
        if unknown:
            raise UsageError(f"--rows: no row {', '.join(unknown)}; `python -m oslkit reproduce "
                             f"--list` lists them")
        chosen = [r for r in chosen if r.id in wanted_ids]
    if not chosen:
        raise UsageError("no row matches both --tables and --rows")
    return chosen


def jobs_to_run(paper: Paper, chosen: Sequence[RowConfig]) -> list[RowConfig]:
    """The rows that run a job for ``chosen``: each one's job-owning row (``row.same_job_as``
    followed), once, in the paper's order."""
    roots = {paper.root(r.id) for r in chosen}
    return [paper.rows[i] for i in paper.ordered() if i in roots]


def complete(job: Path) -> bool:
    """Whether a job folder holds a finished row: a summary of as many trials as it asked."""
    summary, config = job / "summary.csv", job / "config.yaml"
    if not summary.is_file() or not config.is_file():
        return False
    try:
        with open(summary, newline="", encoding="utf-8") as fh:
            row = next(csv.DictReader(fh))
        wanted = int(OmegaConf.load(config).episode.trials)
        return int(row["trials"]) >= wanted
    except (StopIteration, KeyError, ValueError, OSError, AttributeError):
        return False


def _parser(paper: Paper) -> argparse.ArgumentParser:
    tables = ",".join(str(t.number) for t in paper.tables)
    p = argparse.ArgumentParser(
        prog="python -m oslkit reproduce",
        description=f"{paper.title}: run the paper's rows as Hydra multiruns into one folder "
                    "and write report.md / report.html there (the paper's claims checked, our "
                    "rows beside its numbers). Other arguments are Hydra overrides for every "
                    "row (llm_backend=litellm llm_backend.model=..., seed=0,1,2, "
                    "hydra/launcher=joblib, ...).")
    p.add_argument("--tables", help=f"only these tables, e.g. 2,4 (default: {tables})")
    p.add_argument("--rows", help="only these rows, e.g. t4_moth,t5_moth (see --list)")
    p.add_argument("--trials", type=int,
                   help="trials per row, every row (default: each row's own: the paper's)")
    p.add_argument("--per-start", type=int, metavar="K",
                   help="trials from each fixed start, in the rows that start from fixed "
                        "positions (Table 6: K x 5 trials; default 1, the paper's five runs); "
                        "wins over --trials there")
    p.add_argument("--out", help="the sweep folder (default: reproduce/<date>_<time>)")
    p.add_argument("--resume", metavar="DIR",
                   help="run again into DIR the rows it has not finished")
    p.add_argument("--list", action="store_true", help="list the rows and exit")
    p.add_argument("--dry-run", action="store_true",
                   help="print the multirun commands and exit")
    return p


#: the config groups only an LLM row has: overrides of these go to the LLM rows alone, so that
#: ``llm_backend=litellm llm_backend.model=…`` or ``retriever.k=5`` leave the moth and DQN rows be
LLM_KEYS = ("llm_backend", "retriever", "encoder")


def llm_only(override: str) -> bool:
    """Whether an override sets something only an LLM row has (``llm_backend.model=x``,
    ``retriever=qdrant``, ``~encoder.hint``)."""
    key = override.lstrip("+~").split("=", 1)[0]
    return key.split(".", 1)[0].split("@", 1)[0] in LLM_KEYS


def trials_of(row: RowConfig, trials: int | None, per_start: int | None) -> int | None:
    """The trial count a row runs with (None: the row file's own)."""
    if per_start is not None and row.starts:
        return per_start * row.starts
    return trials


def sweeps(chosen: Sequence[RowConfig], sweep_dir: Path, trials: int | None,
           overrides: Sequence[str], per_start: int | None = None) -> list[list[str]]:
    """The multiruns (Hydra arguments) that run ``chosen`` into ``sweep_dir``: the LLM rows
    with every override, the others without the LLM's; one multirun per trial count."""
    groups: dict[tuple[bool, int | None], list[RowConfig]] = {}
    for r in chosen:
        groups.setdefault((r.kind == "llm", trials_of(r, trials, per_start)), []).append(r)
    out = []
    for (llm, n), members in sorted(groups.items(), key=lambda g: not g[0][0]):
        given = _with_llm_groups(overrides) if llm else [o for o in overrides if not llm_only(o)]
        out.append(_hydra_args(members, sweep_dir, n, given))
    return out


#: the options every LLM row selects for the LLM's groups (conf/experiment/*_3shot.yaml)
LLM_GROUPS = {"encoder": "scenario", "retriever": "qdrant", "llm_backend": "smollm2"}


def _with_llm_groups(overrides: Sequence[str]) -> list[str]:
    """``overrides`` with the LLM rows' own option selected for each LLM group whose keys they
    set and whose option they leave alone. Hydra applies a sweep's plain overrides to the
    sweep's base config too, which has no row, so no LLM there: ``retriever.k=5`` alone would
    fail on its ``retriever=none``."""
    chosen = {o.lstrip("+~").split("=", 1)[0] for o in overrides if "=" in o}
    extra = [f"{group}={option}" for group, option in LLM_GROUPS.items()
             if group not in chosen
             and any(o.lstrip("+~").split("=", 1)[0].startswith(group + ".") for o in overrides)]
    return extra + list(overrides)


def _hydra_args(chosen: Sequence[RowConfig], sweep_dir: Path, trials: int | None,
                overrides: Sequence[str]) -> list[str]:
    args = ["--multirun", f"+row={','.join(r.id for r in chosen)}",
            f"hydra.sweep.dir={sweep_dir}", f"hydra.sweep.subdir={SUBDIR}"]
    if trials is not None:
        args.append(f"episode.trials={trials}")
    return args + list(overrides)


#: what ``reproduce`` ran, in the sweep folder, for ``--resume``
INVOCATION = "reproduce.yaml"


def _remember(sweep_dir: Path, paper: Paper, chosen: Sequence[RowConfig], trials: int | None,
              per_start: int | None, overrides: Sequence[str]) -> None:
    from .recording import atomic_write_text

    sweep_dir.mkdir(parents=True, exist_ok=True)
    node = OmegaConf.create({"paper": paper.spec, "rows": [r.id for r in chosen],
                             "trials": trials, "per_start": per_start,
                             "overrides": list(overrides)})
    atomic_write_text(sweep_dir / INVOCATION, OmegaConf.to_yaml(node))


def _recall(sweep_dir: Path, paper: Paper
            ) -> tuple[list[RowConfig], int | None, int | None, list[str]]:
    node = OmegaConf.load(sweep_dir / INVOCATION)
    if node.get("paper") not in (None, paper.spec):
        raise ValueError(f"it reproduces {node.paper}, not {paper.spec}")
    chosen = [paper.rows[i] for i in node.rows]
    trials = None if node.get("trials") is None else int(node.trials)
    per_start = None if node.get("per_start") is None else int(node.per_start)
    return chosen, trials, per_start, [str(o) for o in node.overrides]


#: where ``--resume`` keeps the folders of stopped jobs (hidden: the report skips them)
STOPPED = ".stopped"


def _set_aside_stopped(sweep_dir: Path) -> None:
    """Move the folders of stopped jobs (trials begun, no finished summary) into
    ``<sweep>/.stopped/<job>.<n>``: kept, and out of the report's way, so that the rerun writes
    a fresh folder."""
    for job in sorted(p for p in sweep_dir.iterdir()
                      if p.is_dir() and not p.name.startswith(".")):
        if (job / "trials.csv").exists() and not complete(job):
            n = 1
            while (sweep_dir / STOPPED / f"{job.name}.{n}").exists():
                n += 1
            target = sweep_dir / STOPPED / f"{job.name}.{n}"
            target.parent.mkdir(exist_ok=True)
            shutil.move(str(job), str(target))
            log.info("kept what the stopped job %s finished in %s", job.name, target)


def _list(paper: Paper) -> None:
    for r in rows(paper):
        extra = ""
        if r.ours:
            extra += "  [ours]"
        if r.same_job_as:
            extra += f"  [one job with {paper.root(r.id)}]"
        print(f"{r.id:<26} Table {r.table}  {r.label:<32} {r.describe()}{extra}")


def main(argv: Sequence[str], paper: str | Paper | None = None) -> int:
    """A paper's ``reproduce`` command; returns the exit status. ``paper``: its spec
    (``pkg://package`` or a folder) or the loaded :class:`~oslkit.report.paper.Paper`;
    default: the seed paper."""
    try:
        paper = paper if isinstance(paper, Paper) else load_paper(paper or SEED_PAPER)
    except ReportError as exc:
        print(f"oslkit reproduce: error: {exc}", file=sys.stderr)
        return 2
    args, overrides = _parser(paper).parse_known_args(list(argv))
    bad = [o for o in overrides if o.startswith("-") and o not in ("-m", "--multirun")]
    try:
        if bad:
            raise UsageError(f"unknown option {bad[0]}; see python -m oslkit reproduce --help")
        if args.trials is not None and args.trials < 1:
            raise UsageError(f"--trials must be at least 1; got {args.trials}")
        if args.per_start is not None and args.per_start < 1:
            raise UsageError(f"--per-start must be at least 1; got {args.per_start}")
        if args.resume and (args.out or args.tables or args.rows or args.trials
                            or args.per_start or overrides):
            raise UsageError("--resume DIR runs the sweep in DIR again as it was started: give "
                             "it alone")
        chosen = select(rows(paper), args.tables, args.rows)
        if args.resume:
            sweep_dir = Path(args.resume)
            if not sweep_dir.is_dir():
                raise UsageError(f"--resume {sweep_dir}: no such folder")
    except UsageError as exc:
        print(f"oslkit reproduce: error: {exc}", file=sys.stderr)
        return 2
    overrides = [o for o in overrides if o not in ("-m", "--multirun")]
    if args.list:
        _list(paper)
        return 0
    trials, per_start = args.trials, args.per_start
    if not args.resume:
        stamp = _dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        sweep_dir = Path(args.out) if args.out else Path("reproduce") / stamp
        if not args.dry_run:
            _remember(sweep_dir, paper, chosen, trials, per_start, overrides)
    else:
        # the same sweep again: every job runs; one whose folder holds its finished run exits
        # at once, a stopped one's folder is moved aside first
        try:
            chosen, trials, per_start, overrides = _recall(sweep_dir, paper)
        except (OSError, KeyError, ValueError, TypeError) as exc:
            print(f"oslkit reproduce: error: --resume {sweep_dir}: no readable "
                  f"{INVOCATION} ({exc}); was it written by `reproduce`?", file=sys.stderr)
            return 2
        if not args.dry_run:
            _set_aside_stopped(sweep_dir)
        overrides = overrides + ["output.skip_complete=true"]
    shared = [r for r in chosen if r.same_job_as]
    for r in shared:
        log.info("row %s shares the job of %s (%s)", r.id, paper.root(r.id),
                 paper.repeat_note(r.id))
    runs = sweeps(jobs_to_run(paper, chosen), sweep_dir, trials, overrides, per_start)
    if args.dry_run:
        for hydra_args in runs:
            print("python -m oslkit " + " ".join(shlex.quote(a) for a in hydra_args))
        if not runs:
            print("(nothing to run)")
        return 0
    status = 0
    from .app import run_hydra

    for hydra_args in runs:
        status = run_hydra(hydra_args) or status
        if status in (130, 143):  # Ctrl-C / SIGTERM: stop, report what finished
            break
    return _report(sweep_dir, paper, status)


def _report(sweep_dir: Path, paper: Paper, status: int) -> int:
    """Write the sweep's report, also after a failed or interrupted sweep (what finished is
    reported); the sweep's own status wins."""
    if not sweep_dir.is_dir():
        return status
    from .report import build_report

    try:
        paths = build_report(sweep_dir, paper=paper.spec, title=paper.title)
        log.info("report: %s and %s", paths.md, paths.html)
        print(f"report: {paths.html}", file=sys.stderr)
    except Exception as exc:  # the sweep's results are on disk either way
        log.error("could not write the report of %s: %s (python -m oslkit report %s retries)",
                  sweep_dir, exc, sweep_dir)
        return status or 1
    return status
