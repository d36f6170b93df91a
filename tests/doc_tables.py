"""Tables in the docs that a documented command reproduces, and the check that they still do.

**The marker.** A results table in ``README.md`` or ``docs/*.md`` that a command prints is
announced by an HTML comment on the line right before it (before its opening fence when the
table is in a fenced block; Markdown renders nothing of the comment)::

    <!-- reproduces: python -m oslkit +experiment=original_moth -->
    ```
    | experiment | trials | success rate [95% CI] | ... |
    |---|---|---|...|
    | original_moth | 100 | 57/100 = 0.57 [0.47, 0.66] | ... |
    ```

Options go in parentheses after ``reproduces``, comma-separated:

* ``slow`` — the command takes more than ~20 s: its check runs with ``pytest -m slow``;
* ``cpu=<signature>`` — the numbers depend on the CPU (torch's kernels, the bundled LLM's
  bfloat16 or float32), so they are claimed for one machine only: the signature is
  :func:`results_baseline.cpu_signature` of the machine that made them (``python
  tests/doc_tables.py`` prints this machine's), the prose beside the table names that machine
  in words, and the check is skipped elsewhere;
* ``cache=KEY`` — for a slow row: rows with the same key share one cache, so that the second
  loads what the first built (the original- and flipped-map rows of one DQN snapshot). Every
  other slow row gets a cache of its own, so that its command runs as from an empty cache —
  as a reader's first run does — whichever rows run before it (a DQN snapshot continued from a
  shorter training differs from one trained in one go).

A run's ``summary.md`` has one row, so a marker stands for one row of its table; a table of
several runs has its markers stacked on consecutive lines, one per row, in the rows' order. The
options are a row's own: a slow row, or one claimed for one CPU, does not take the table's
other rows out of the default check.

**What must match.** Every column of the documented table is a column of the run's
``summary.md`` (by its header; a table may leave columns out), and every cell of the row is
the run's, character for character after collapsing whitespace. The one freedom: the first
cell of a row may add a note after the run's value, ``arena_moth (counter-turning casts)`` or
``arena_dqn, 1000 training episodes`` for ``arena_dqn``.

The commands must be ``python -m oslkit …`` single runs (no shell, no ``--multirun``); the
check adds ``hydra.run.dir``, ``cache_dir``, ``output.plot=false`` and
``output.progress=false``, so a marker must not set those itself.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

ROOT = Path(__file__).resolve().parent.parent

#: ``<!-- reproduces: CMD -->`` or ``<!-- reproduces (OPTIONS): CMD -->``, alone on its line
MARKER = re.compile(r"^<!--\s*reproduces\s*(?:\((?P<options>[^)]*)\))?\s*:"
                    r"\s*(?P<command>.*?)\s*-->\s*$")
#: a line that opens or closes a fenced block (``` or ~~~, with an optional info string)
FENCE = re.compile(r"^\s*(```|~~~)")
#: keys the check sets on every command (a marker that set them would fight the check)
RESERVED_KEYS = ("hydra.run.dir", "hydra.sweep.dir", "cache_dir", "output.plot", "output.progress")
PREFIX = ["python", "-m", "oslkit"]


@dataclass(frozen=True)
class Marker:
    """One ``<!-- reproduces … -->`` comment: the command and its options."""

    command: str
    slow: bool = False
    cpu: str | None = None  # the signature of the only machine the numbers are claimed for
    cache: str | None = None  # rows with the same key share a cache
    line: int = 0  # 1-based, in its file

    @property
    def argv(self) -> list[str]:
        """The command's words (``python`` still first: the check puts its own interpreter)."""
        return shlex.split(self.command)


@dataclass(frozen=True)
class DocTable:
    """A marked table: where it is, its markers, its header and its rows of cells."""

    path: Path
    line: int  # 1-based line of the header row
    markers: tuple[Marker, ...]
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]

    @property
    def id(self) -> str:
        """A test id: the file relative to the repository and the table's line."""
        try:
            rel = self.path.relative_to(ROOT)
        except ValueError:
            rel = self.path
        return f"{rel}:{self.line}"


@dataclass
class Scan:
    """What :func:`scan` found: the marked tables, and the markers it could not use."""

    tables: list[DocTable] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def doc_files(root: Path = ROOT) -> list[Path]:
    """The Markdown files whose tables are checked: the README and ``docs/*.md``."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def split_row(line: str) -> tuple[str, ...]:
    """The cells of a Markdown table row, stripped, whitespace collapsed (``\\|`` is a cell's
    own bar, not a separator)."""
    body = line.strip()
    if body.startswith("|"):
        body = body[1:]
    if body.endswith("|") and not body.endswith("\\|"):
        body = body[:-1]
    return tuple(" ".join(cell.split()) for cell in re.split(r"(?<!\\)\|", body))


def parse_table(lines: Sequence[str]) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """(header, rows) of the Markdown table made by ``lines`` (the separator row dropped)."""
    rows = [split_row(ln) for ln in lines if ln.strip().startswith("|")]
    if len(rows) < 2 or not all(re.fullmatch(r":?-+:?", c) for c in rows[1]):
        raise ValueError("not a Markdown table: a header row and a |---| row are needed")
    return rows[0], rows[2:]


def parse_options(text: str | None, where: str) -> dict[str, object]:
    """``slow``, ``cpu=SIGNATURE`` and ``cache=KEY`` from a marker's parentheses (ValueError
    for others, and for a shared cache on a quick row, which uses the test session's)."""
    options: dict[str, object] = {}
    for word in (w.strip() for w in (text or "").split(",")):
        if not word:
            continue
        key, eq, value = word.partition("=")
        if word == "slow":
            options["slow"] = True
        elif eq and key.strip() in ("cpu", "cache") and value.strip():
            options[key.strip()] = value.strip()
        else:
            raise ValueError(f"{where}: unknown marker option {word!r} "
                             f"(known: slow, cpu=SIGNATURE, cache=KEY)")
    if "cache" in options and not options.get("slow"):
        raise ValueError(f"{where}: cache=KEY is for slow rows (a quick row uses the test cache)")
    return options


def check_command(marker: Marker, where: str) -> None:
    """ValueError unless the marker's command is a plain ``python -m oslkit`` single run."""
    argv = marker.argv
    if argv[:3] != PREFIX:
        raise ValueError(f"{where}: the command must start with 'python -m oslkit': "
                         f"{marker.command!r}")
    if any(a in ("-m", "--multirun") for a in argv[3:]):
        raise ValueError(f"{where}: a multirun's table is not checked (one run per marker)")
    for arg in argv[3:]:
        if arg.lstrip("+~").split("=", 1)[0] in RESERVED_KEYS:
            raise ValueError(f"{where}: {arg!r} is set by the check itself; leave it out")


def scan_text(path: Path, text: str) -> Scan:
    """The marked tables of one Markdown text (markers inside fenced blocks are examples)."""
    found = Scan()
    lines = text.splitlines()
    in_fence = False
    pending: list[Marker] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        match = MARKER.match(line.strip()) if not in_fence else None
        if match:
            where = f"{path.name}:{i + 1}"
            try:
                options = parse_options(match["options"], where)
                marker = Marker(match["command"], line=i + 1, **options)  # type: ignore[arg-type]
                check_command(marker, where)
                pending.append(marker)
            except ValueError as exc:
                found.problems.append(str(exc))
            i += 1
            continue
        if pending:
            # the line after the markers: the table itself, or the fence that holds it
            fenced = bool(FENCE.match(line))
            start = i + 1 if fenced else i
            end = start
            while end < len(lines) and lines[end].strip().startswith("|"):
                end += 1
            where = f"{path.name}:{pending[0].line}"
            try:
                header, rows = parse_table(lines[start:end])
                if len(rows) != len(pending):
                    raise ValueError(f"{len(pending)} marker(s) for {len(rows)} rows: one a row")
                found.tables.append(DocTable(path, start + 1, tuple(pending), header, tuple(rows)))
            except ValueError as exc:
                found.problems.append(f"{where}: the marker is not followed by its table ({exc})")
            pending = []
            # past the table, and past its closing fence (else it would read as an opening one)
            i = end + 1 if fenced and end < len(lines) and FENCE.match(lines[end]) else end
            continue
        if FENCE.match(line):
            in_fence = not in_fence
        i += 1
    if pending:
        found.problems.append(f"{path.name}:{pending[0].line}: the marker is not followed by "
                              f"its table")
    return found


def scan(paths: Sequence[Path] | None = None) -> Scan:
    """Every marked table of ``paths`` (default: :func:`doc_files`)."""
    result = Scan()
    for path in paths if paths is not None else doc_files():
        found = scan_text(path, path.read_text(encoding="utf-8"))
        result.tables += found.tables
        result.problems += found.problems
    return result


def run_marker(marker: Marker, run_dir: Path, cache_dir: Path, cwd: Path,
               env: Mapping[str, str], timeout: float) -> dict[str, str]:
    """Run the marker's command into ``run_dir``; the row of its ``summary.md``, keyed by the
    header. AssertionError (with the output's tail) when the command fails."""
    argv = [sys.executable, *marker.argv[1:], f"hydra.run.dir={run_dir}", f"cache_dir={cache_dir}",
            "output.plot=false", "output.progress=false"]
    done = subprocess.run(argv, cwd=cwd, env=dict(env), capture_output=True, text=True,
                          encoding="utf-8", timeout=timeout)
    assert done.returncode == 0, (f"`{marker.command}` exited with {done.returncode}:\n"
                                  f"{(done.stdout + done.stderr)[-3000:]}")
    header, rows = parse_table((run_dir / "summary.md").read_text(encoding="utf-8").splitlines())
    assert len(rows) == 1, f"`{marker.command}`'s summary.md has {len(rows)} rows, not one"
    return dict(zip(header, rows[0]))


def same_cell(documented: str, produced: str, first: bool) -> bool:
    """Whether a documented cell states the run's: equal, or (first column only) the run's
    value followed by a note in parentheses or after a comma."""
    if documented == produced:
        return True
    return first and documented.startswith((produced + " (", produced + ", "))


def compare_row(header: Sequence[str], documented: Sequence[str],
                produced: Mapping[str, str]) -> list[str]:
    """What differs between a documented row (under ``header``) and the row its command
    produced; empty when every documented cell is the run's. Each difference names the column."""
    if len(documented) != len(header):
        return [f"the row has {len(documented)} cells for {len(header)} columns"]
    diffs: list[str] = []
    for k, (column, cell) in enumerate(zip(header, documented)):
        if column not in produced:
            diffs.append(f"column {column!r} is not in the run's summary (its columns: "
                         f"{list(produced)})")
        elif not same_cell(cell, produced[column], first=k == 0):
            diffs.append(f"column {column!r}: the docs say {cell!r}, the command gives "
                         f"{produced[column]!r}")
    return diffs


def main() -> int:
    """List the marked tables and this machine's CPU signature (for a ``cpu=`` marker)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from results_baseline import cpu_signature

    found = scan()
    print(f"this machine's CPU signature: {cpu_signature()}")
    for table in found.tables:
        print(f"{table.id}: {len(table.rows)} row(s)")
        for marker in table.markers:
            options = ", ".join(["slow"] * marker.slow + [f"cpu={marker.cpu}"] * bool(marker.cpu)
                                + [f"cache={marker.cache}"] * bool(marker.cache))
            print(f"    {marker.command}{f'   ({options})' if options else ''}")
    for problem in found.problems:
        print(f"problem: {problem}")
    return 1 if found.problems else 0


if __name__ == "__main__":
    sys.exit(main())
