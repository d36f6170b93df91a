"""A paper's published tables, and which of our runs is which of its rows.

A paper is a folder (or a package, ``pkg://…``) holding three things:

* ``reproduction.yaml`` (the manifest): the paper's name and title, which data file holds its
  numbers, where its row configs are, the tables' headings, which tables share a setup, and
  its claims (:mod:`oslkit.report.claims`);
* the data file: the paper's numbers as printed — per table its ``columns`` and ``rows``; a
  row's columns other than ``sr`` (``[successes, trials]``), ``sr_fraction``, ``td_m`` and
  ``st_s`` are its label (``{algorithm: DQN, training_episodes: 1000}`` is "DQN, 1000
  training episodes"); ``notes`` say how the tables relate;
* the row configs (Hydra's ``row`` group, ``+row=<id>``): one per published row, whose
  ``row.label`` is the paper's label, and the rows we add (``row.ours`` says why);
  ``row.same_job_as`` makes a row share another's job.

:func:`load_paper` reads and checks all three: a published row with a missing or malformed
number, a table no row config belongs to, or a label no row config carries is one
:class:`ReportError` naming the row (exit status 2), never an empty cell.

Nothing here knows a particular paper: the seed paper is data (``pkg://oslkit.seed_paper``,
its rows in oslkit's ``conf/row``); a second one is a folder or package of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from omegaconf import OmegaConf

from .collect import Job, ReportError

__all__ = ["MANIFEST", "Paper", "PaperTable", "Published", "RowConfig", "load_paper",
           "paper_spec_of", "resolve_folder"]

#: the manifest's name in a paper's folder
MANIFEST = "reproduction.yaml"
_PKG = "pkg://"
#: the data file's columns that are numbers, not the row's label
METRICS = ("sr", "sr_fraction", "td_m", "st_s")
KINDS = ("llm", "moth", "dqn")


# ----------------------------------------------------------------------------- published rows
@dataclass(frozen=True)
class Published:
    """One row of a paper's table as printed: its label, SR, TD (m) and ST (s)."""

    table: int
    #: its place in the table (1: the first row)
    index: int
    label: str
    #: the label columns and their values
    fields: Mapping[str, Any]
    sr: float
    td_m: float
    st_s: float
    #: successes and trials, where the paper's numbers give them (``sr: [8, 10]``, or a
    #: fraction of runs the manifest counts)
    successes: int | None = None
    trials: int | None = None
    #: where the trial count comes from, in words
    trials_from: str = ""

    def sr_text(self) -> str:
        if self.successes is not None and self.trials:
            return f"{self.successes}/{self.trials} = {self.sr:.2f}"
        return f"{self.sr:.2f}"

    @property
    def speed_mps(self) -> float:
        """The average speed the row implies: its travel distance over its search time."""
        return self.td_m / self.st_s

    def speed_text(self) -> str:
        return f"{self.td_m:g} m / {self.st_s:g} s = {self.speed_mps:.3f} m/s"

    @property
    def numbers(self) -> tuple[float, float, float]:
        return (self.sr, self.td_m, self.st_s)

    def numbers_text(self) -> str:
        return f"{self.sr_text()}, {self.td_m:g} m, {self.st_s:g} s"

    def outside(self, low: float, high: float) -> bool | None:
        """Whether the published SR lies outside [low, high]; None when the interval is unknown."""
        if math.isnan(low) or math.isnan(high):
            return None
        return not (low - 1e-12 <= self.sr <= high + 1e-12)


def _label(fields: Mapping[str, Any]) -> str:
    """``{algorithm: DQN, training_episodes: 1000}`` → ``DQN, 1000 training episodes``."""
    parts = []
    for column, value in fields.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            parts.append(str(value))
        else:
            parts.append(f"{value:g} {column.replace('_', ' ')}")
    return ", ".join(parts)


# ----------------------------------------------------------------------------- row configs
@dataclass(frozen=True)
class RowConfig:
    """One row config (``<rows>/<id>.yaml``, ``+row=<id>``)."""

    id: str
    table: int
    label: str
    #: ``llm``, ``moth`` or ``dqn``
    kind: str
    experiment: str
    #: what the row sets beyond its experiment and setups, as overrides (``policy.episodes=1000``)
    settings: tuple[str, ...] = ()
    #: the configs its defaults add, as overrides without the ``+`` (``row/pace=paper``)
    setups: tuple[str, ...] = ()
    #: why a row that the paper does not have is here; None for a published row
    ours: str | None = None
    #: the row whose job this row shares
    same_job_as: str | None = None
    #: fixed starts that the trials cycle through (Table 6: 5); None: random starts
    starts: int | None = None
    #: the row file's own trial count
    trials: int | None = None
    path: str = ""

    def describe(self) -> str:
        """The row's experiment, setups and what sets it apart, as on the command line."""
        return " ".join([f"+experiment={self.experiment}",
                         *(f"+{s}" for s in self.setups), *self.settings])


def _read_row(path: Any) -> RowConfig:
    node = OmegaConf.create(path.read_text(encoding="utf-8"))
    where = f"row config {getattr(path, 'name', path)}"
    row = node.get("row")
    if row is None:
        raise ReportError(f"{where}: it has no 'row' block (row.id, row.table, row.label, "
                          f"row.kind)")
    defaults = OmegaConf.to_container(node).get("defaults", []) or []
    experiment = next((d["/experiment"] for d in defaults
                       if isinstance(d, dict) and "/experiment" in d), "")
    # the configs its defaults add besides the experiment (/row/pace/paper: +row/pace=paper)
    setups = tuple(d.lstrip("/").rsplit("/", 1)[0] + "=" + d.rsplit("/", 1)[1]
                   for d in defaults if isinstance(d, str) and d.startswith("/")
                   and "/" in d.lstrip("/"))
    try:
        out = RowConfig(
            id=str(row.id), table=int(row.table), label=str(row.label), kind=str(row.kind),
            experiment=str(experiment), settings=_own_settings(node), setups=setups,
            ours=str(row.ours) if row.get("ours") else None,
            same_job_as=str(row.same_job_as) if row.get("same_job_as") else None,
            starts=int(row.starts) if row.get("starts") is not None else None,
            trials=int(node.episode.trials) if node.get("episode") and
            node.episode.get("trials") is not None else None,
            path=str(path))
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise ReportError(f"{where}: row.id, row.table, row.label and row.kind are needed "
                          f"({exc})") from None
    if out.kind not in KINDS:
        raise ReportError(f"{where}: row.kind is one of {', '.join(KINDS)}; got {out.kind!r}")
    if not experiment:
        raise ReportError(f"{where}: its defaults name no /experiment")
    if Path(str(getattr(path, "name", path))).stem != out.id:
        raise ReportError(f"{where}: row.id is {out.id!r}, not the file's name")
    return out


def _own_settings(node: Any) -> tuple[str, ...]:
    """A row file's settings beyond its defaults list, its ``row`` block and the trial count,
    as dotted ``key=value`` overrides."""
    own = OmegaConf.to_container(node, resolve=False)
    for key in ("defaults", "row"):
        own.pop(key, None)
    episode = own.get("episode") or {}
    episode.pop("trials", None)
    if not episode:
        own.pop("episode", None)

    def flat(prefix: str, value: Any) -> list[str]:
        if isinstance(value, dict):
            return [item for k, v in value.items() for item in flat(f"{prefix}{k}.", v)]
        if isinstance(value, bool):
            value = str(value).lower()
        elif isinstance(value, list):
            value = "[" + ",".join(map(str, value)) + "]"
        return [f"{prefix[:-1]}={value}"]

    return tuple(flat("", own))


# ----------------------------------------------------------------------------- the paper
@dataclass(frozen=True)
class PaperTable:
    number: int
    about: str
    heading: str
    published: tuple[Published, ...]
    #: the sub-headings of the rows we add and of the rows run on a real robot
    ours_heading: str = "Rows of ours, not in the paper"
    robot_heading: str = ""
    #: the setup the table shares with others (its time limit applies to them all)
    setup: str = ""
    #: how the paper's runs were made, in words (Table 6: "one run from each of five starts")
    paper_starts: str = ""


@dataclass
class Paper:
    """A paper's tables, its rows as configs, its claims: what :func:`load_paper` read."""

    spec: str
    name: str
    title: str
    #: the paper, in words
    description: str
    #: the data file's own ``source``, and where the data file is
    source: str
    data_path: str
    notes: tuple[str, ...]
    tables: tuple[PaperTable, ...]
    rows: dict[str, RowConfig]
    claims: tuple[Any, ...] = ()
    setups: tuple[tuple[str, tuple[int, ...]], ...] = ()
    rows_folder: str = ""
    _published: dict[str, Published] = field(default_factory=dict)

    def table(self, number: int) -> PaperTable:
        return next(t for t in self.tables if t.number == number)

    def published(self, row_id: str) -> Published | None:
        """The published row a row config stands for (None: a row of ours)."""
        return self._published.get(row_id)

    def config_of(self, published: Published) -> RowConfig:
        return next(r for r in self.rows.values()
                    if r.table == published.table and r.ours is None
                    and r.label == published.label)

    def root(self, row_id: str) -> str:
        """The row whose job ``row_id`` shares (itself, where it shares none)."""
        seen = []
        while self.rows[row_id].same_job_as:
            seen.append(row_id)
            row_id = self.rows[row_id].same_job_as
        return row_id

    def group(self, row_id: str) -> list[str]:
        """Every row that shares ``row_id``'s job, in table order."""
        root = self.root(row_id)
        return [r for r in self.ordered() if self.root(r) == root]

    def ordered(self) -> list[str]:
        """Row ids in the paper's order: per table its published rows as printed, then ours."""
        out: list[str] = []
        for t in self.tables:
            out += [self.config_of(p).id for p in t.published]
            out += [r.id for r in self.ours_of(t.number)]
        return out

    def ours_of(self, table: int) -> list[RowConfig]:
        """The rows of ours in a table: the LLM's first, then moth, then DQN; by id."""
        return sorted((r for r in self.rows.values() if r.table == table and r.ours),
                      key=lambda r: (KINDS.index(r.kind), r.id))

    def time_limit(self, table: int) -> tuple[float | None, str]:
        """The time limit the paper's numbers imply for a table's setup, and how: every row of
        the setup's tables that failed all its trials lists the same search time."""
        tables = next((t for _, t in self.setups if table in t), (table,))
        failed = [p for t in self.tables if t.number in tables for p in t.published
                  if p.sr == 0]
        where = (f"Table {tables[0]}" if len(tables) == 1
                 else "Tables " + ", ".join(map(str, tables)))
        if not failed:
            return None, (f"not implied: no row of {where} failed every trial "
                          "(the paper states none here)")
        times = {p.st_s for p in failed}
        rows = "; ".join(f"Table {p.table}'s \"{p.label}\": "
                         + (f"{p.successes}/{p.trials}" if p.trials else f"{p.sr:g}")
                         + f", {p.st_s:g} s" for p in failed)
        if len(times) > 1:
            return None, ("not implied: the rows that failed every trial list different times "
                          f"({rows})")
        value = times.pop()
        return value, (f"{value:g} s — the rows that found the source in none of their trials "
                       f"list that search time ({rows}): each trial ran to the limit"
                       + (f"; taken for all of {where} (one simulation setup)"
                          if len(tables) > 1 else ""))

    def repeat_note(self, row_id: str) -> str | None:
        """What the paper's numbers say of a row that shares another row's job: the paper
        printed the same run twice (equal numbers), or ran the setting twice."""
        target = self.rows[row_id].same_job_as
        if target is None:
            return None
        mine, theirs = self.published(row_id), self.published(target)
        other = self.rows[target]
        name = f"Table {other.table}'s \"{other.label}\""
        if mine is None or theirs is None:
            return f"the same job as {name} ({other.id}): the same config"
        if mine.numbers == theirs.numbers:
            return (f"the paper repeats {name} here (the same numbers: {mine.numbers_text()}); "
                    f"one job here too ({self.root(row_id)})")
        return (f"the paper ran this setting again for {name} (separate runs: "
                f"{theirs.numbers_text()} there, {mine.numbers_text()} here); ours is one job "
                f"for both ({self.root(row_id)}): the same config and seed would repeat the same "
                f"trials (seed=0,1 gives a second sample)")


# ----------------------------------------------------------------------------- loading
def resolve_folder(spec: str | Path) -> Any:
    """The folder (a Path or an importlib Traversable) of a paper spec: ``pkg://package`` or a
    folder path."""
    text = str(spec)
    if text.startswith(_PKG):
        package = text[len(_PKG):].replace("/", ".").strip(".")
        try:
            return resources.files(package)
        except (ModuleNotFoundError, TypeError, ValueError) as exc:
            raise ReportError(f"paper {text}: the package {package!r} cannot be imported "
                              f"({exc})") from None
    folder = Path(text)
    if not folder.is_dir():
        raise ReportError(f"paper {text}: no such folder (a paper is a folder or a pkg:// "
                          f"package holding {MANIFEST})")
    return folder


def _yaml(item: Any, where: str) -> Any:
    try:
        text = item.read_text(encoding="utf-8")
    except (OSError, FileNotFoundError) as exc:
        raise ReportError(f"cannot read {where}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ReportError(f"{where} is not valid YAML: {exc}") from None


_CACHE: dict[str, Paper] = {}


def load_paper(spec: str | Path, *, cache: bool = True) -> Paper:
    """Read and check a paper (its manifest, data file and row configs); ReportError naming
    the row for anything that does not fit."""
    key = str(spec)
    if cache and key in _CACHE:
        return _CACHE[key]
    folder = resolve_folder(spec)
    manifest = _yaml(folder.joinpath(MANIFEST), f"{key}/{MANIFEST}")
    if not isinstance(manifest, dict):
        raise ReportError(f"{key}/{MANIFEST}: expected a mapping")
    for k in ("name", "data", "rows"):
        if not manifest.get(k):
            raise ReportError(f"{key}/{MANIFEST}: '{k}' is missing")
    data_where = f"{key}/{manifest['data']}"
    data = _yaml(folder.joinpath(str(manifest["data"])), data_where)
    rows_folder = _rows_folder(folder, str(manifest["rows"]), key)
    try:
        row_files = sorted((f for f in rows_folder.iterdir() if f.name.endswith(".yaml")),
                           key=lambda f: f.name)
    except (OSError, FileNotFoundError):
        raise ReportError(f"{key}/{MANIFEST}: its rows folder {manifest['rows']} does not "
                          f"exist") from None
    configs = [_read_row(f) for f in row_files]
    paper = _build(key, manifest, data, data_where, configs, str(rows_folder))
    if cache:
        _CACHE[key] = paper
    return paper


def _rows_folder(folder: Any, rows: str, spec: str) -> Any:
    """The manifest's ``rows``: a folder beside it, or ``pkg://package/sub/folder``."""
    if not rows.startswith(_PKG):
        return folder.joinpath(rows)
    package, _, sub = rows[len(_PKG):].partition("/")
    try:
        base = resources.files(package)
    except (ModuleNotFoundError, TypeError, ValueError) as exc:
        raise ReportError(f"{spec}/{MANIFEST}: rows {rows}: the package {package!r} cannot be "
                          f"imported ({exc})") from None
    return base.joinpath(sub) if sub else base


def _number(row: Mapping[str, Any], key: str, at: str, *, positive: bool = True) -> float:
    if key not in row or row[key] is None:
        raise ReportError(f"{at}: {key} is missing")
    value = row[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise ReportError(f"{at}: {key} must be a number, got {value!r}")
    if positive and value <= 0:
        raise ReportError(f"{at}: {key} must be > 0, got {value!r}")
    return float(value)


def _published_rows(t: Mapping[str, Any], where: str, meta: Mapping[str, Any]) -> list[Published]:
    number = t["id"]
    columns = t.get("columns")
    if not isinstance(columns, list) or not columns:
        raise ReportError(f"{where}: table {number}: 'columns' must list the table's columns")
    label_columns = [c for c in columns if c not in METRICS]
    if not label_columns:
        raise ReportError(f"{where}: table {number}: no label column among {columns}")
    rows = t.get("rows")
    if not isinstance(rows, list) or not rows:
        raise ReportError(f"{where}: table {number} has no rows")
    trials_note = meta.get("paper_trials")
    out = []
    for i, r in enumerate(rows, 1):
        if not isinstance(r, dict):
            raise ReportError(f"{where}: table {number}, row {i}: expected a mapping, got {r!r}")
        fields = {c: r[c] for c in label_columns if r.get(c) is not None}
        label = _label(fields) or "?"
        at = f"{where}: table {number}, row {i} ({label})"
        unknown = sorted(set(r) - set(columns))
        if unknown:
            raise ReportError(f"{at}: {', '.join(unknown)} is not one of the table's columns "
                              f"{columns}")
        if not fields:
            raise ReportError(f"{at}: it has none of the label columns {label_columns}")
        successes = trials = None
        trials_from = ""
        if "sr" in r:
            sr = r["sr"]
            if (not isinstance(sr, list) or len(sr) != 2
                    or not all(isinstance(x, int) and not isinstance(x, bool) for x in sr)
                    or not 0 <= sr[0] <= sr[1] or sr[1] == 0):
                raise ReportError(f"{at}: sr must be [successes, trials] with 0 <= successes "
                                  f"<= trials, trials > 0; got {sr!r}")
            successes, trials = sr
            value = successes / trials
            trials_from = "the data file's sr: [successes, trials]"
        elif "sr_fraction" in r:
            value = _number(r, "sr_fraction", at, positive=False)
            if not 0 <= value <= 1:
                raise ReportError(f"{at}: sr_fraction must be in [0, 1], got {value!r}")
            if trials_note:
                trials = int(trials_note)
                k = value * trials
                if abs(k - round(k)) > 1e-9:
                    raise ReportError(f"{at}: sr_fraction {value:g} of {trials} runs is not a "
                                      "whole number of runs")
                successes = int(round(k))
                trials_from = (f"sr_fraction × the table's {trials} runs (the data file: "
                               f"\"{meta.get('paper_trials_from')}\")")
        else:
            raise ReportError(f"{at}: sr (or sr_fraction) is missing")
        out.append(Published(table=number, index=i, label=label, fields=fields, sr=value,
                             td_m=_number(r, "td_m", at), st_s=_number(r, "st_s", at),
                             successes=successes, trials=trials, trials_from=trials_from))
    labels = [p.label for p in out]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise ReportError(f"{where}: table {number}: two rows are labelled {twice[0]!r}")
    return out


def _build(spec: str, manifest: dict, data: Any, where: str, configs: Sequence[RowConfig],
           rows_folder: str) -> Paper:
    if not isinstance(data, dict) or not isinstance(data.get("tables"), list):
        raise ReportError(f"{where}: expected a mapping with a list 'tables'")
    metas = {}
    for k, v in (manifest.get("tables") or {}).items():
        try:
            metas[int(k)] = dict(v or {})
        except (TypeError, ValueError):
            raise ReportError(f"{spec}/{MANIFEST}: tables: {k!r} is no table number") from None
    setups = tuple((str(s.get("name") or ""), tuple(int(n) for n in s.get("tables") or ()))
                   for s in manifest.get("setups") or ())
    by_table: dict[int, list[RowConfig]] = {}
    for c in configs:
        by_table.setdefault(c.table, []).append(c)
    ids = [c.id for c in configs]
    if len(set(ids)) != len(ids):
        raise ReportError(f"{spec}: two row configs share an id")

    tables: list[PaperTable] = []
    published: dict[str, Published] = {}
    for t in data["tables"]:
        if not isinstance(t, dict) or isinstance(t.get("id"), bool) or not isinstance(
                t.get("id"), int):
            raise ReportError(f"{where}: every table needs an integer 'id'; got {t!r:.80}")
        number = t["id"]
        meta = metas.get(number)
        if meta is None or number not in by_table:
            raise ReportError(
                f"{where}: table {number} is unknown here: "
                + ("no row config belongs to it (row.table: "
                   f"{number})" if number not in by_table else
                   f"{MANIFEST} has no entry for it under 'tables'")
                + f"; the known tables are {', '.join(map(str, sorted(metas)))}")
        if meta.get("paper_trials_from") and meta["paper_trials_from"] not in str(
                t.get("about") or ""):
            raise ReportError(f"{where}: table {number}: {MANIFEST} counts its runs from "
                              f"\"{meta['paper_trials_from']}\", which its 'about' does not say")
        rows = _published_rows(t, where, meta)
        paper_rows = {c.label: c for c in by_table[number] if c.ours is None}
        for p in rows:
            config = paper_rows.pop(p.label, None)
            if config is None:
                labels = sorted(c.label for c in by_table[number] if c.ours is None)
                raise ReportError(
                    f"{where}: table {number}, row {p.index} ({p.label}): no row config has "
                    f"this label (row.table: {number}, row.label: {p.label!r}); the table's "
                    f"row configs are labelled {', '.join(repr(x) for x in labels) or 'nothing'}")
            published[config.id] = p
        for c in paper_rows.values():
            raise ReportError(f"row config {c.id} (Table {number}): its label {c.label!r} "
                              f"matches no row of the paper's Table {number} in {where}; a row "
                              "the paper does not have says why in row.ours")
        setup = next((name for name, nums in setups if number in nums), "")
        tables.append(PaperTable(
            number=number, about=str(t.get("about") or ""),
            heading=str(meta.get("heading") or f"Table {number}: {t.get('about') or ''}"),
            published=tuple(rows),
            ours_heading=str(meta.get("ours_heading") or "Rows of ours, not in the paper"),
            robot_heading=str(meta.get("robot_heading") or ""), setup=setup,
            paper_starts=str(meta.get("paper_starts") or "")))
    known = {t.number for t in tables}
    for c in configs:
        if c.table not in known:
            raise ReportError(f"row config {c.id}: table {c.table} is not in {where} (its "
                              f"tables are {', '.join(map(str, sorted(known)))})")
    rows = {c.id: c for c in configs}
    for c in configs:
        seen = [c.id]
        target = c.same_job_as
        while target:
            if target not in rows:
                raise ReportError(f"row config {c.id}: row.same_job_as {target!r} is no row")
            if target in seen:
                raise ReportError(f"row config {c.id}: row.same_job_as goes round in a circle "
                                  f"({' -> '.join(seen + [target])})")
            if rows[target].kind != c.kind:
                raise ReportError(f"row config {c.id}: it shares the job of {target}, a "
                                  f"{rows[target].kind} row")
            seen.append(target)
            target = rows[target].same_job_as
    paper = Paper(spec=spec, name=str(manifest["name"]),
                  title=str(manifest.get("title") or f"Reproduction: {manifest['name']}"),
                  description=str(manifest.get("paper") or manifest["name"]),
                  source=str(data.get("source") or ""), data_path=where,
                  notes=tuple(str(n) for n in data.get("notes") or ()), tables=tuple(tables),
                  rows=rows, setups=setups, rows_folder=rows_folder, _published=published)
    from .claims import parse_claims

    paper.claims = tuple(parse_claims(manifest.get("claims") or [], paper,
                                      f"{spec}/{MANIFEST}"))
    return paper


def paper_spec_of(job: Job) -> str | None:
    """The paper a job ran a row of (its config's ``row.paper``), None for no row. A row job
    from before rows named their paper (``row.id`` alone) is the seed paper's, whose rows
    those were."""
    value = job.value("row.paper")
    if value:
        return str(value)
    if job.value("row.id"):
        from ..seed_paper import PAPER

        return PAPER
    return None
