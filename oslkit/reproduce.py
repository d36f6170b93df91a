"""``python -m oslkit reproduce``: every row of the paper's Tables 2–6 as one Hydra multirun, and
the report of the sweep at its end.

A row is a config of the ``row`` group (``conf/row/<id>.yaml``): an experiment, the overrides
that make it that row (``policy.episodes=3000``, ``retriever.k=0``), the paper's 10 trials,
and ``row.table`` / ``row.label`` for the report. The command is a thin layer over

    python -m oslkit --multirun +row=t2_original_0shot,t2_original_3shot,… hydra.sweep.dir=reproduce/<time> \\
        hydra.sweep.subdir='${row.id}_s${seed}'

so any override a run takes (``llm_backend=litellm llm_backend.model=…``, ``seed=0,1,2`` as a
sweep, ``hydra/launcher=joblib``) goes through as it is, those of the LLM's own groups
(``llm_backend``, ``retriever``, ``encoder``) to the LLM rows only: the LLM rows and the others
run as two multiruns into the same folder. Each job writes into ``<sweep>/<row id>_s<seed>/``. ``--resume DIR`` runs the same sweep again into ``DIR``: a job
whose folder holds its finished run exits at once (``output.skip_complete``), a stopped one
runs again after its folder (what it finished) is moved to ``<sweep>/.stopped/<job>.<n>``,
and LLM replies already paid for come back from the response cache.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import logging
import shlex
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from omegaconf import OmegaConf

__all__ = ["Row", "main", "rows"]

log = logging.getLogger("oslkit.reproduce")

#: where the job folders of a sweep are named: one per row and seed
SUBDIR = "${row.id}_s${seed}"


@dataclass(frozen=True)
class Row:
    """One row of the paper's tables, as ``conf/row/<id>.yaml`` defines it."""

    id: str
    table: int
    label: str
    experiment: str
    #: ``llm``, ``dqn`` or ``moth``: the LLM rows alone take the LLM's overrides
    kind: str
    #: what the row sets beyond its experiment (``policy.episodes=1000``), as overrides; the
    #: trial count, which ``--trials`` sets for every row, left out
    settings: tuple[str, ...] = ()

    def describe(self) -> str:
        """The row's experiment and what sets it apart, as on the command line."""
        return " ".join([f"+experiment={self.experiment}", *self.settings])


def _row_folder() -> Path:
    from . import conf  # the packaged config folder (oslkit.conf is conf/)

    return Path(conf.__file__).parent / "row"


def rows() -> list[Row]:
    """Every row config, in table order."""
    out = []
    for path in sorted(_row_folder().glob("*.yaml")):
        node = OmegaConf.load(path)
        defaults = OmegaConf.to_container(node).get("defaults", [])
        experiment = next((d["/experiment"] for d in defaults
                           if isinstance(d, dict) and "/experiment" in d), "")
        out.append(Row(str(node.row.id), int(node.row.table), str(node.row.label),
                       str(experiment), str(node.row.kind), _own_settings(node)))
    return sorted(out, key=lambda r: (r.table, r.id))


def _own_settings(node: Any) -> tuple[str, ...]:
    """A row file's settings beyond its defaults list, its ``row`` block and the trial count,
    as dotted ``key=value`` overrides."""
    own = OmegaConf.to_container(node, resolve=False)
    for key in ("defaults", "row"):
        own.pop(key, None)
    (own.get("episode") or {}).pop("trials", None)

    def flat(prefix: str, value: Any) -> list[str]:
        if isinstance(value, dict):
            return [item for k, v in value.items() for item in flat(f"{prefix}{k}.", v)]
        return [f"{prefix[:-1]}={value}"]

    return tuple(flat("", own))


class UsageError(Exception):
    """A wrong option of the command (exit status 2, one line)."""


def select(all_rows: Sequence[Row], tables: str | None, ids: str | None) -> list[Row]:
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


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m oslkit reproduce",
        description="Run the rows of the paper's Tables 2-6 as one multirun and write "
                    "report.md / report.html into the sweep folder. Other arguments are "
                    "Hydra overrides for every row (llm_backend=litellm "
                    "llm_backend.model=..., seed=0,1,2, hydra/launcher=joblib, ...).")
    p.add_argument("--tables", help="only these tables, e.g. 2,4 (default: 2,3,4,5,6)")
    p.add_argument("--rows", help="only these rows, e.g. t4_moth,t5_moth (see --list)")
    p.add_argument("--trials", type=int, help="trials per row (default: the paper's 10)")
    p.add_argument("--out", help="the sweep folder (default: reproduce/<date>_<time>)")
    p.add_argument("--resume", metavar="DIR",
                   help="run again into DIR the rows it has not finished")
    p.add_argument("--list", action="store_true", help="list the rows and exit")
    p.add_argument("--dry-run", action="store_true",
                   help="print the multirun command and exit")
    return p


#: the config groups only an LLM row has: overrides of these go to the LLM rows alone, so that
#: ``llm_backend=litellm llm_backend.model=…`` or ``retriever.k=5`` leave the moth and DQN rows be
LLM_KEYS = ("llm_backend", "retriever", "encoder")


def llm_only(override: str) -> bool:
    """Whether an override sets something only an LLM row has (``llm_backend.model=x``,
    ``retriever=qdrant``, ``~encoder.hint``)."""
    key = override.lstrip("+~").split("=", 1)[0]
    return key.split(".", 1)[0].split("@", 1)[0] in LLM_KEYS


def sweeps(chosen: Sequence[Row], sweep_dir: Path, trials: int | None,
           overrides: Sequence[str]) -> list[list[str]]:
    """The multiruns (Hydra arguments) that run ``chosen`` into ``sweep_dir``: one for the LLM
    rows with every override, one for the others without the LLM's."""
    llm = [r for r in chosen if r.kind == "llm"]
    rest = [r for r in chosen if r.kind != "llm"]
    out = []
    if llm:
        out.append(_hydra_args(llm, sweep_dir, trials, _with_llm_groups(overrides)))
    if rest:
        out.append(_hydra_args(rest, sweep_dir, trials, [o for o in overrides if not llm_only(o)]))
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


def _hydra_args(chosen: Sequence[Row], sweep_dir: Path, trials: int | None,
                overrides: Sequence[str]) -> list[str]:
    args = ["--multirun", f"+row={','.join(r.id for r in chosen)}",
            f"hydra.sweep.dir={sweep_dir}", f"hydra.sweep.subdir={SUBDIR}"]
    if trials is not None:
        args.append(f"episode.trials={trials}")
    return args + list(overrides)


#: what ``reproduce`` ran, in the sweep folder, for ``--resume``
INVOCATION = "reproduce.yaml"


def _remember(sweep_dir: Path, chosen: Sequence[Row], trials: int | None,
              overrides: Sequence[str]) -> None:
    from .recording import atomic_write_text

    sweep_dir.mkdir(parents=True, exist_ok=True)
    node = OmegaConf.create({"rows": [r.id for r in chosen], "trials": trials,
                             "overrides": list(overrides)})
    atomic_write_text(sweep_dir / INVOCATION, OmegaConf.to_yaml(node))


def _recall(sweep_dir: Path) -> tuple[list[Row], int | None, list[str]]:
    node = OmegaConf.load(sweep_dir / INVOCATION)
    by_id = {r.id: r for r in rows()}
    chosen = [by_id[i] for i in node.rows]
    trials = None if node.trials is None else int(node.trials)
    return chosen, trials, [str(o) for o in node.overrides]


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


def main(argv: Sequence[str]) -> int:
    """The ``reproduce`` command; returns the exit status."""
    args, overrides = _parser().parse_known_args(list(argv))
    bad = [o for o in overrides if o.startswith("-") and o not in ("-m", "--multirun")]
    try:
        if bad:
            raise UsageError(f"unknown option {bad[0]}; see python -m oslkit reproduce --help")
        if args.trials is not None and args.trials < 1:
            raise UsageError(f"--trials must be at least 1; got {args.trials}")
        if args.resume and (args.out or args.tables or args.rows or args.trials or overrides):
            raise UsageError("--resume DIR runs the sweep in DIR again as it was started: give "
                             "it alone")
        chosen = select(rows(), args.tables, args.rows)
        if args.resume:
            sweep_dir = Path(args.resume)
            if not sweep_dir.is_dir():
                raise UsageError(f"--resume {sweep_dir}: no such folder")
    except UsageError as exc:
        print(f"oslkit reproduce: error: {exc}", file=sys.stderr)
        return 2
    overrides = [o for o in overrides if o not in ("-m", "--multirun")]
    if args.list:
        for r in rows():
            print(f"{r.id:<26} Table {r.table}  {r.label:<24} {r.describe()}")
        return 0
    if not args.resume:
        stamp = _dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
        sweep_dir = Path(args.out) if args.out else Path("reproduce") / stamp
        if not args.dry_run:
            _remember(sweep_dir, chosen, args.trials, overrides)
    else:
        # the same sweep again: every job runs; one whose folder holds its finished run exits
        # at once, a stopped one's folder is moved aside first
        try:
            chosen, args.trials, overrides = _recall(sweep_dir)
        except (OSError, KeyError, ValueError, TypeError) as exc:
            print(f"oslkit reproduce: error: --resume {sweep_dir}: no readable "
                  f"{INVOCATION} ({exc}); was it written by `reproduce`?", file=sys.stderr)
            return 2
        if not args.dry_run:
            _set_aside_stopped(sweep_dir)
        overrides = overrides + ["output.skip_complete=true"]
    runs = sweeps(chosen, sweep_dir, args.trials, overrides)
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
    return _report(sweep_dir, status)


def _report(sweep_dir: Path, status: int) -> int:
    """Write the sweep's report, also after a failed or interrupted sweep (what finished is
    reported); the sweep's own status wins."""
    if not sweep_dir.is_dir():
        return status
    try:
        from .report import build_report
    except ImportError:  # pragma: no cover - the report package ships with oslkit
        return status
    try:
        paths = build_report(sweep_dir, title="Reproduction of the paper's Tables 2-6")
        log.info("report: %s and %s", paths.md, paths.html)
        print(f"report: {paths.html}", file=sys.stderr)
    except Exception as exc:  # the sweep's results are on disk either way
        log.error("could not write the report of %s: %s (python -m oslkit report %s retries)",
                  sweep_dir, exc, sweep_dir)
        return status or 1
    return status
