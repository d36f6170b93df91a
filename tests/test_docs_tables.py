"""The results tables in README.md and docs/*.md are what their documented commands print.

A row announced by ``<!-- reproduces: python -m oslkit … -->`` (the convention is in
``tests/doc_tables.py``: one marker a row, stacked before the table) is checked by running the
command and comparing the documented row with the run's ``summary.md``, cell for cell. A
failure means the docs are stale, or a change altered results: rerun the command and update the
table (and say why in the commit), or fix the change.

* No option: the command takes seconds; it runs in the default suite.
* ``slow``: it runs with ``pytest -m slow``.
* ``cpu=SIGNATURE``: its numbers depend on the CPU (torch kernels, bfloat16 or float32); it is
  skipped, with the reason, on any other machine.
* ``cache=KEY``: slow rows with the same key share a cache; other slow rows have their own.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest

import doc_tables
from testenv import cli_env
from results_baseline import cpu_signature

SCAN = doc_tables.scan()

#: seconds one documented command may take (a slow one builds memories or trains networks)
TIMEOUT_S = {False: 300, True: 3600}


def _rows() -> list[object]:
    """One test per marked row: (table, row index), slow-marked where its marker says so."""
    return [pytest.param(table, n, id=f"{table.id} row {n + 1}",
                         marks=[pytest.mark.slow] if marker.slow else [])
            for table in SCAN.tables for n, marker in enumerate(table.markers)]


def test_every_marker_is_well_formed_and_followed_by_its_table() -> None:
    assert not SCAN.problems, "\n".join(SCAN.problems)


def test_the_readme_moth_table_is_among_the_checked_ones() -> None:
    # guards the scanner itself: a marker regex that matched nothing would pass every check
    readme = [t for t in SCAN.tables if t.path.name == "README.md"]
    assert any(m.command == "python -m oslkit +experiment=original_moth" and not m.slow
               for t in readme for m in t.markers)


@pytest.fixture(scope="session")
def shared_cache(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """``shared_cache(key)``: the cache of the rows whose markers say ``cache=key``."""
    caches: dict[str, Path] = {}

    def _cache(key: str) -> Path:
        if key not in caches:
            caches[key] = tmp_path_factory.mktemp(f"docs-cache-{key}")
        return caches[key]

    return _cache


@pytest.mark.parametrize("table, n", _rows())
def test_the_documented_row_is_what_its_command_prints(
        table: doc_tables.DocTable, n: int, tmp_path: Path, cache_dir: Path,
        shared_cache: Callable[[str], Path]) -> None:
    marker = table.markers[n]
    here = cpu_signature()
    if marker.cpu and marker.cpu != here:
        pytest.skip(f"{table.id} row {n + 1}: its numbers depend on the CPU and are claimed for "
                    f"CPU signature {marker.cpu} only (the text beside the table names the "
                    f"machine); this machine's is {here}")
    # A slow command builds memories or trains networks under fixed names in its cache: give it
    # a cache of its own (or the one its marker shares), so that what other tests stored under
    # those names with other settings cannot stand in for it (tests/test_results_baseline.py
    # does the same), and a DQN snapshot is trained in one go, as from a reader's empty cache.
    # The quick ones only read plume frames, which the cache keys by their whole config.
    if not marker.slow:
        cache = cache_dir
    else:
        cache = shared_cache(marker.cache) if marker.cache else tmp_path / "cache"
    produced = doc_tables.run_marker(marker, tmp_path / "run", cache, cwd=tmp_path,
                                     env=cli_env(cache), timeout=TIMEOUT_S[marker.slow])
    diffs = doc_tables.compare_row(table.header, table.rows[n], produced)
    assert not diffs, (f"{table.id} row {n + 1} no longer matches `{marker.command}`:\n"
                       + "\n".join(diffs))


# --- the checker itself, on texts written here ---------------------------------------------------
DOC = """\
Some prose.

<!-- reproduces: python -m oslkit +experiment=original_moth -->
```
| experiment | trials | success rate [95% CI] |
|---|---|---|
| original_moth | 100 | 57/100 = 0.57 [0.47, 0.66] |
```

<!-- reproduces (slow, cpu=abc): python -m oslkit +experiment=arena_moth episode.trials=50 -->
<!-- reproduces (slow, cache=knn): python -m oslkit +experiment=arena_knn episode.trials=50 -->
| experiment | search time (s) |
|---|---:|
| arena_moth (counter-turning casts) | 54.8 ± 30.3 |
| arena_knn | 32.5 ± 11.4 |

```markdown
<!-- reproduces: python -m oslkit this is an example inside a fence, not a marker -->
```
"""
RUN = {"experiment": "original_moth", "trials": "100",
       "success rate [95% CI]": "57/100 = 0.57 [0.47, 0.66]", "timeout": "0"}


def test_the_scanner_reads_fenced_bare_and_stacked_tables() -> None:
    found = doc_tables.scan_text(Path("doc.md"), DOC)
    assert found.problems == []
    first, second = found.tables
    assert (first.line, [m.slow for m in first.markers]) == (5, [False])
    assert first.rows == (("original_moth", "100", "57/100 = 0.57 [0.47, 0.66]"),)
    assert [m.command.split()[-2:] for m in second.markers] == [
        ["+experiment=arena_moth", "episode.trials=50"],
        ["+experiment=arena_knn", "episode.trials=50"]]
    assert [(m.slow, m.cpu, m.cache) for m in second.markers] == [(True, "abc", None),
                                                                  (True, None, "knn")]


def test_the_documented_cells_must_be_the_runs() -> None:
    table = doc_tables.scan_text(Path("doc.md"), DOC).tables[0]
    assert doc_tables.compare_row(table.header, table.rows[0], RUN) == []  # timeout left out: fine
    changed = {**RUN, "success rate [95% CI]": "57/100 = 0.57 [0.47, 0.67]"}
    (diff,) = doc_tables.compare_row(table.header, table.rows[0], changed)
    assert "column 'success rate [95% CI]'" in diff and "0.67" in diff
    renamed = {("trial count" if k == "trials" else k): v for k, v in RUN.items()}
    (diff,) = doc_tables.compare_row(table.header, table.rows[0], renamed)
    assert "column 'trials' is not in the run's summary" in diff


def test_only_the_first_cell_may_add_a_note() -> None:
    assert doc_tables.same_cell("arena_moth (counter-turning casts)", "arena_moth", first=True)
    assert doc_tables.same_cell("arena_dqn, 1000 training episodes", "arena_dqn", first=True)
    assert not doc_tables.same_cell("arena_moths", "arena_moth", first=True)
    assert not doc_tables.same_cell("50 (of 50)", "50", first=False)


@pytest.mark.parametrize("marker, problem", [
    ("<!-- reproduces (fast): python -m oslkit x=1 -->", "unknown marker option 'fast'"),
    ("<!-- reproduces (cache=a): python -m oslkit x=1 -->", "cache=KEY is for slow rows"),
    ("<!-- reproduces: oslkit +experiment=original_moth -->", "must start with 'python -m oslkit'"),
    ("<!-- reproduces: python -m oslkit --multirun seed=0,1 -->", "multirun"),
    ("<!-- reproduces: python -m oslkit cache_dir=/tmp/c -->", "set by the check itself"),
])
def test_a_bad_marker_is_reported(marker: str, problem: str) -> None:
    found = doc_tables.scan_text(Path("doc.md"), f"{marker}\n| a |\n|---|\n| 1 |\n")
    assert len(found.problems) == 1 and problem in found.problems[0]


def test_a_marker_without_a_table_is_reported() -> None:
    found = doc_tables.scan_text(Path("doc.md"), "<!-- reproduces: python -m oslkit -->\n\ntext\n")
    assert found.tables == [] and "not followed by its table" in found.problems[0]


def test_a_table_needs_one_marker_a_row() -> None:
    text = ("<!-- reproduces: python -m oslkit +experiment=original_moth -->\n"
            "| a |\n|---|\n| 1 |\n| 2 |\n")
    (problem,) = doc_tables.scan_text(Path("doc.md"), text).problems
    assert "1 marker(s) for 2 rows" in problem
