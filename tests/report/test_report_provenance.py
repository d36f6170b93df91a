"""What made each row, in the report: every job's provenance.json (written by the real runs of
conftest.py's fixtures) shown per row and in full, a table whose rows were made with different
versions flagged with what differs, an old folder without provenance.json reported as "not
recorded", and the decisions section saying what each job recorded."""

from __future__ import annotations

import importlib.metadata as md
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

from oslkit import __version__
from oslkit.report import build_report

from _reportruns import md_tables, report_env, section


def _provenance(job: Path) -> dict:
    return json.loads((job / "provenance.json").read_text(encoding="utf-8"))


def _set(job: Path, change) -> None:
    """Stand in for a job made by another oslkit: edit its provenance.json."""
    record = _provenance(job)
    change(record)
    (job / "provenance.json").write_text(json.dumps(record), encoding="utf-8")


def _alike(sweep: Path) -> None:
    """Give every job job 0's git state: the fixture's runs are real, and whoever edits this
    checkout while they run makes their dirty trees differ (which the report rightly flags)."""
    git = _provenance(sweep / "0")["git"]
    for job in ("1", "2"):
        _set(sweep / job, lambda r: r.update(git=git))


def _chapters(text: str) -> dict[str, str]:
    """{heading: its text} of a Markdown report's ``## `` sections."""
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def _warnings(chapter: str) -> list[str]:
    return [line[4:] for line in chapter.splitlines() if line.startswith("> ⚠ ")]


def _table_chapter(chapters: dict[str, str], number: int) -> str:
    return next(text for title, text in chapters.items() if title.startswith(f"Table {number}:"))


def test_every_row_and_job_says_what_made_it(sweep: Path) -> None:
    _alike(sweep)
    paths = build_report(sweep, maps=False)
    text = paths.md.read_text(encoding="utf-8")
    assert "do not record the version" not in text
    header = _chapters(text)["What was run"]
    record = _provenance(sweep / "0")
    commit = (record["git"] or {}).get("commit")
    made = f"oslkit {__version__} @ " + (commit[:10] if commit else "not a git checkout")
    assert f"runs made with {made}" in header
    # the sweep folder's own record: the command that launched the moth multirun
    assert "**sweep started by**: `python -m oslkit --multirun +row=t4_moth,t5_moth" in header

    tables = md_tables(text)
    moth = next(r for r in section(tables, 4) if r["row"] == "Moth-inspired method")
    assert moth["made with"].startswith(made)
    llm = next(r for r in section(tables, 2) if r["row"] == "3-shot, flipped map")
    assert llm["made with"].startswith(made) and llm["made with"].endswith("; scripted")
    dqn = next(r for r in section(tables, 4) if r["row"] == "DQN, 1000 training episodes")
    assert dqn["made with"] == ""
    chapters = _chapters(text)
    assert not any(_warnings(_table_chapter(chapters, n)) for n in (2, 4, 5))  # one oslkit

    full = {r["job"]: r for r in tables["Provenance"]}
    assert set(full) == {"0", "1", "2"}
    for job, row in full.items():
        record = _provenance(sweep / job)
        assert row["oslkit"] == record["oslkit"] == __version__
        for name in ("numpy", "hydra-core"):
            assert f"{name} {md.version(name)}" in row["packages"]
        assert row["Python"] == ".".join(map(str, sys.version_info[:3]))
        assert row["command"] == record["command"]["line"].replace("|", "\\|")
    assert full["2"]["LLM"] == "scripted" and full["0"]["LLM"] == "—"

    page = paths.html.read_text(encoding="utf-8")
    cell = re.search(r'<tr[^>]*data-job="0"[^>]*data-table="4"[^>]*>.*?<td class="made"([^>]*)>',
                     page)
    assert cell, "no made-with cell in Table 4's moth row"
    assert f'data-oslkit="{__version__}"' in cell.group(1)
    assert f'data-commit="{commit or ""}"' in cell.group(1)
    assert page.count('<tr data-job="') >= 6  # the jobs table and the provenance table
    assert 'id="provenance"' in page and '<p class="note provenance-differs"' not in page


def test_rows_made_with_different_versions_are_flagged(sweep: Path) -> None:
    """Job 2 (the LLM run) as if made at another commit with another torch: Table 5, where it
    sits beside job 1, says so and names both values; the tables of one job each do not."""
    _alike(sweep)
    torch_here = _provenance(sweep / "1")["packages"]["torch"] or "not installed"

    def older(record: dict) -> None:
        record["packages"]["torch"] = "2.12.0"
        record["git"] = {"checkout": "/elsewhere", "commit": "0123456789abcdef" * 2 + "01234567",
                         "dirty": False, "changes": 0, "changes_sha": None}

    _set(sweep / "2", older)
    paths = build_report(sweep, maps=False)
    text = paths.md.read_text(encoding="utf-8")
    chapters = _chapters(text)
    (warning,) = _warnings(_table_chapter(chapters, 5))
    assert warning.startswith("The rows of this table were made with different git commit "
                              "and torch — git commit: ")
    assert "0123456789 (job 2)" in warning
    assert f"torch: {torch_here} (job 1); 2.12.0 (job 2)" in warning
    for number in (2, 4):
        assert not _warnings(_table_chapter(chapters, number))
    five = {r["job"].split(":")[0]: r for r in section(md_tables(text), 5) if r["job"] != "—"}
    assert five["2"]["made with"].startswith(f"oslkit {__version__} @ 0123456789")
    assert "torch 2.12.0" in five["2"]["made with"]
    assert f"torch {torch_here}" in five["1"]["made with"]
    header = _chapters(text)["What was run"]
    assert "(jobs 0, 1)" in header and "0123456789 (job 2)" in header

    page = paths.html.read_text(encoding="utf-8")
    notes = re.findall(r'<p class="note provenance-differs" data-differs="([^"]*)">', page)
    assert notes == ["git pkg:torch"]


def test_an_llm_dtype_that_differs_is_flagged(sweep: Path) -> None:
    """Two LLM jobs of one row, one in bfloat16 and one in float32 (dtype=auto on two CPUs)."""
    _alike(sweep)
    shutil.copytree(sweep / "2", sweep / "3")
    for job, dtype in (("2", "bfloat16"), ("3", "float32")):
        _set(sweep / job, lambda r, d=dtype: r["llm"].update(dtype="auto", dtype_used=d))
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    (warning,) = _warnings(_table_chapter(_chapters(text), 2))
    assert "LLM dtype: bfloat16 (job 2); float32 (job 3)" in warning
    # the moth row beside them in Table 5 has no LLM: that is no difference
    assert "LLM model" not in warning
    header = _chapters(text)["What was run"]  # the LLM line says the dtype each ran in
    assert "mode threshold), bfloat16" in header and "mode threshold), float32" in header


def test_folders_without_provenance_still_report(sweep: Path) -> None:
    """Folders from before provenance.json: "not recorded", per row, per job, in the header."""
    _alike(sweep)
    (sweep / "1" / "provenance.json").unlink()
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    tables = md_tables(text)
    moth = next(r for r in section(tables, 5) if r["row"] == "Moth-inspired method")
    assert moth["made with"] == "not recorded"
    assert {r["job"]: r["oslkit"] for r in tables["Provenance"]}["1"] == "not recorded"
    (warning,) = _warnings(_table_chapter(_chapters(text), 5))
    assert warning.startswith("What made job 1 is not recorded (no provenance.json)")
    assert "not recorded for job 1 (no provenance.json)" in _chapters(text)["What was run"]

    for job in ("0", "2"):
        (sweep / job / "provenance.json").unlink()
    (sweep / "provenance.json").unlink()
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    header = _chapters(text)["What was run"]
    assert "what made the runs is not recorded" in header and "sweep started by" not in header
    assert {r["oslkit"] for r in md_tables(text)["Provenance"]} == {"not recorded"}
    assert not any(_warnings(c) for c in _chapters(text).values())  # nothing to compare


def test_the_decisions_section_says_what_each_job_recorded(sweep: Path, cache_dir: Path) -> None:
    """A DQN job (a real one, trained for 4 episodes) records its decisions too: the section
    lists it as the DQN's, with what it recorded, not as an LLM job."""
    tiny = ["task.n_envs=4", "task.batch_size=16", "task.buffer_size=1000",
            "task.learning_starts=32", "task.gradient_steps=1", "task.device=cpu",
            "task.curve_every=2", "episode.time_limit_s=40"]
    done = subprocess.run(
        [sys.executable, "-m", "oslkit", "+experiment=dqn_original", "policy.episodes=4",
         "policy.train_overrides=[" + ",".join(f'"{o}"' for o in tiny) + "]",
         "episode.trials=2", f"cache_dir={cache_dir}", "output.progress=false",
         "output.plot=false", f"hydra.run.dir={sweep / '3'}"],
        cwd=sweep, env=report_env(cache_dir), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    paths = build_report(sweep, maps=False)
    decisions = _chapters(paths.md.read_text(encoding="utf-8"))["Decisions"]
    assert "The LLM (and knn) jobs" not in decisions
    assert "policy dqn (q_max): `3`" in decisions
    llm = re.search(r"policy llm \(([^)]*)\): `2`", decisions)
    assert llm, decisions
    first = json.loads((sweep / "2" / "decisions.jsonl").read_text().splitlines()[0])
    assert llm.group(1).split(", ") == [k for k in first if k not in (
        "trial", "step", "action", "label", "heading_rad", "speed_mps")]
    page = paths.html.read_text(encoding="utf-8")
    assert "LLM (and knn)" not in page and "policy dqn (q_max): 3" in page
