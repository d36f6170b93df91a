"""The report of run and sweep folders (oslkit.report): its tables hold the job folders'
summary.csv numbers, the paper column reads the paper-tables file, an interrupted sweep
rebuilds, and ``python -m oslkit report DIR`` says what is wrong with bad input (exit 2)."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from oslkit.cli import run_command
from oslkit.metrics import wilson_interval
from oslkit.report import ReportError, build_report, collect, load_paper_tables
from oslkit.report.figures import WorldMaps, panel_for
from oslkit.report.model import INSIDE, OUTSIDE

from _reportruns import MOTH_TRIALS, md_tables as _md_tables, report_env
from _reportruns import section as _section


def _summary(job: Path) -> dict[str, str]:
    with open(job / "summary.csv", newline="", encoding="utf-8") as fh:
        return next(csv.DictReader(fh))


def _check_cells(row: dict[str, str], s: dict[str, str]) -> None:
    """The row's SR [CI], TD ± sd and ST ± sd are summary.csv's, rounded as printed."""
    m = re.fullmatch(r"(\d+)/(\d+) = ([\d.]+) \[([\d.]+), ([\d.]+)\]", row["SR [95% CI]"])
    assert m, row
    assert (int(m[1]), int(m[2])) == (int(s["successes"]), int(s["trials"]))
    assert [float(x) for x in m.groups()[2:]] == [
        round(float(s[c]), 2) for c in ("success_rate", "success_ci_low", "success_ci_high")]
    td = [float(x) for x in row["TD (m)"].split(" ± ")]
    assert td == [round(float(s["distance_m_mean"]), 2), round(float(s["distance_m_sd"]), 2)]
    st = [float(x) for x in row["ST (s)"].split(" ± ")]
    assert st == [round(float(s["time_s_mean"]), 1), round(float(s["time_s_sd"]), 1)]


# ----------------------------------------------------------------------------- the tables
def test_tables_hold_the_summary_csv_numbers(sweep: Path) -> None:
    paths = build_report(sweep)
    assert paths.md == sweep / "report.md" and paths.html == sweep / "report.html"
    tables = _md_tables(paths.md.read_text(encoding="utf-8"))
    moth = next(r for r in _section(tables, 4) if r["row"] == "Moth")
    assert moth["job"].startswith("0: original_moth")
    _check_cells(moth, _summary(sweep / "0"))
    flipped = next(r for r in _section(tables, 5) if r["row"] == "Moth")
    _check_cells(flipped, _summary(sweep / "1"))
    # the LLM job is Table 2's "3-shot, flipped" and Table 5's LLM row
    for number, label in ((2, "3-shot, flipped"), (5, "LLM")):
        row = next(r for r in _section(tables, number) if r["row"] == label)
        assert row["job"].startswith("2: flipped_3shot")
        _check_cells(row, _summary(sweep / "2"))
        assert "fallback" in row["notes"]
    # rows of a table that this sweep did not run are listed as such, and no paper value is
    # invented: the packaged file has none transcribed
    dqn = next(r for r in _section(tables, 4) if r["row"] == "DQN 1000")
    assert dqn["SR [95% CI]"] == "not in this folder"
    assert {r["paper SR"] for t in (2, 4, 5) for r in _section(tables, t)} == {"—"}
    text = paths.md.read_text(encoding="utf-8")
    assert "paper's published values are not transcribed" in text
    assert "SmolLM2-135M" in text and "llm_backend=scripted" in text
    assert "report_files/success_rates.png" in text
    for png in ("success_rates.png", "trajectories_table-4.png", "trajectories_table-5.png"):
        assert (sweep / "report_files" / png).stat().st_size > 5000
    assert not list(sweep.glob(".report*.tmp"))  # written atomically, nothing left over


def test_wilson_intervals_are_the_runs(sweep: Path) -> None:
    """Each job's interval is the 95 % Wilson interval of its own successes and trials."""
    for job in collect(sweep).jobs:
        s = job.summary
        assert (s.success_ci_low, s.success_ci_high) == pytest.approx(
            wilson_interval(s.successes, s.trials), abs=1e-12)


def test_the_paper_column_reads_the_paper_tables_file(sweep: Path, tmp_path: Path) -> None:
    """Made-up published numbers in a temporary file: they are shown, and a published SR outside
    our interval is marked (one inside is not)."""
    packaged = Path(__file__).parents[2] / "oslkit" / "report" / "paper_tables.yaml"
    data = yaml.safe_load(packaged.read_text(encoding="utf-8"))
    ours = {name: _summary(sweep / name) for name in ("0", "1")}
    for table in data["tables"]:
        for row in table["rows"]:
            if (table["table"], row["label"]) == (4, "Moth"):  # far above our interval
                row.update(sr=0.99, td_m=9.87, td_sd_m=1.23, st_s=432.1, paper_trials=None,
                           source="made up for a test")
            if (table["table"], row["label"]) == (5, "Moth"):  # our own rate: inside
                row.update(sr=float(ours["1"]["success_rate"]), td_m=1.5, st_s=60.0,
                           paper_trials=MOTH_TRIALS, source="made up for a test")
    fake = tmp_path / "paper.yaml"
    fake.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
    assert float(ours["0"]["success_ci_high"]) < 0.99

    paths = build_report(sweep, paper_tables=fake, title="made-up paper", maps=False)
    text = paths.md.read_text(encoding="utf-8")
    assert text.startswith("# made-up paper")
    tables = _md_tables(text)
    four = next(r for r in _section(tables, 4) if r["row"] == "Moth")
    assert (four["paper SR"], four["paper TD (m)"], four["paper ST (s)"]) == (
        "0.99", "9.87 ± 1.23", "432.1")
    assert four["paper SR in our CI"] == OUTSIDE
    five = next(r for r in _section(tables, 5) if r["row"] == "Moth")
    k = round(float(ours["1"]["success_rate"]) * MOTH_TRIALS)
    assert five["paper SR"] == f"{k}/{MOTH_TRIALS} = {float(ours['1']['success_rate']):.2f}"
    assert five["paper SR in our CI"] == INSIDE
    assert "not transcribed" not in text.split("## ")[0]  # the header no longer says so
    html = paths.html.read_text(encoding="utf-8")
    assert html.count('<tr class="outside"') == 1


def test_seeds_of_one_row_are_pooled(sweep: Path, cache_dir: Path) -> None:
    """A second seed of the original-map moth job (a real run, as ``seed=0,1`` makes): Table 4's
    moth row lists both jobs and a pooled row of their 2 × 6 trials, with the Wilson interval of
    the summed successes and the mean and sd over all the trials."""
    done = subprocess.run(
        [sys.executable, "-m", "oslkit", "+experiment=original_moth",
         f"episode.trials={MOTH_TRIALS}", "seed=1", f"cache_dir={cache_dir}",
         "output.progress=false", "output.plot=false", f"hydra.run.dir={sweep / '3'}"],
        cwd=sweep, env=report_env(cache_dir), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    paths = build_report(sweep, maps=False)
    four = [r for r in _section(_md_tables(paths.md.read_text(encoding="utf-8")), 4)
            if r["row"] == "Moth"]
    assert [r["job"].split(":")[0] for r in four] == ["0", "3", "pooled"], four
    assert four[2]["job"] == "pooled: 2 jobs, seeds 0, 1 (0, 3)"
    s0, s1 = _summary(sweep / "0"), _summary(sweep / "3")
    k, n = int(s0["successes"]) + int(s1["successes"]), 2 * MOTH_TRIALS
    low, high = wilson_interval(k, n)
    assert four[2]["SR [95% CI]"] == f"{k}/{n} = {k / n:.2f} [{low:.2f}, {high:.2f}]"
    trials = [row for job in ("0", "3") for row in csv.DictReader(
        open(sweep / job / "trials.csv", newline="", encoding="utf-8"))]
    dist = [float(t["distance_m"]) for t in trials]
    mean = sum(dist) / len(dist)
    sd = (sum((d - mean) ** 2 for d in dist) / (len(dist) - 1)) ** 0.5
    assert four[2]["TD (m)"] == f"{mean:.2f} ± {sd:.2f}"
    html = paths.html.read_text(encoding="utf-8")
    assert re.search(r'<tr class="pooled" data-pooled="0 3" data-table="4" data-row="Moth"', html)
    # the flipped map's moth job differs in more than its seed: not pooled with anything
    assert [r["job"].split(":")[0] for r in _section(_md_tables(
        paths.md.read_text(encoding="utf-8")), 5) if r["row"] == "Moth"] == ["1"]


def test_the_packaged_paper_tables_cover_tables_2_to_6_and_invent_nothing() -> None:
    paper = load_paper_tables()
    assert [t.table for t in paper.tables] == [2, 3, 4, 5, 6]
    labels = {(r.table, r.label) for t in paper.tables for r in t.rows}
    assert {(2, "3-shot, flipped"), (3, "Hint Only"), (4, "DQN 1000"), (5, "Moth"),
            (6, "Adaptive-No Hint, 3-shot"), (6, "DQN")} <= labels
    for t in paper.tables:
        for r in t.rows:  # a published number always says where it comes from
            assert r.transcribed != r.source.startswith("not transcribed"), (t.table, r.label)
    dqn = next(r for r in paper.tables[2].rows if r.label == "DQN 3000")
    assert dict(dqn.match)["policy.episodes"] == 3000
    assert dict(dqn.match)["experiment"] == "dqn_original"


# ----------------------------------------------------------------------------- interrupted
def test_an_interrupted_sweep_rebuilds(sweep: Path) -> None:
    """Job 1 stopped after 2 trials without writing summary.csv, job 3 never started: the report
    summarises job 1 from trials.csv and marks it, and lists job 3 as not run."""
    (sweep / "1" / "summary.csv").unlink()
    lines = (sweep / "1" / "trials.csv").read_text().splitlines()
    (sweep / "1" / "trials.csv").write_text("\n".join(lines[:3]) + "\n")
    (sweep / "3").mkdir()
    (sweep / "4" / ".hydra").mkdir(parents=True)  # Hydra made the folder, the job died at once

    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    assert not GlobalHydra.instance().is_initialized()  # build_report is free of Hydra state
    tables = _md_tables(text)
    jobs = {r["job"]: r for r in tables["Jobs"]}
    assert jobs["1"]["status"] == f"incomplete: 2 of {MOTH_TRIALS} trials"
    assert jobs["1"]["numbers from"] == "trials.csv"
    assert jobs["3"]["status"] == "not run" and jobs["4"]["status"] == "not run"
    row = next(r for r in _section(tables, 5) if r["row"] == "Moth")
    kept = list(csv.DictReader(lines[:3]))
    k = sum(r["outcome"] == "success" for r in kept)
    lo, hi = wilson_interval(k, 2)
    assert row["SR [95% CI]"] == f"{k}/2 = {k / 2:.2f} [{lo:.2f}, {hi:.2f}]"
    assert "incomplete: 2 of" in row["notes"]
    # the finished job's row is unchanged
    _check_cells(next(r for r in _section(tables, 4) if r["row"] == "Moth"), _summary(sweep / "0"))


def test_a_single_run_folder(real_runs: dict[str, Path], tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(real_runs["llm"], run)
    collection = collect(run)
    assert collection.kind == "run" and [j.status for j in collection.jobs] == ["complete"]
    text = build_report(run, maps=False).md.read_text(encoding="utf-8")
    assert "## Decisions" in text and "one run" in text
    _check_cells(next(r for r in _section(_md_tables(text), 2) if r["row"] == "3-shot, flipped"),
                 _summary(run))


def test_trajectory_segments_know_surge_from_cast(sweep: Path) -> None:
    job = collect(sweep).jobs[0]
    worlds = WorldMaps(enabled=False)
    panel = panel_for(job, "moth", worlds, n_trials=2)
    assert panel is not None and panel.wind_relative and len(panel.traces) == 2
    assert [t.trial for t in panel.traces] == [0, 1]  # the same trials (starts) in every job
    actions = {a for t in panel.traces for a in t.actions[:-1]}
    assert actions and actions <= {0.0, 1.0, 2.0}  # WIND_RELATIVE: 0 surge, 1/2 cast
    job.config["policy"]["name"] = "dqn"  # a compass action set: one colour
    assert not WorldMaps(enabled=True).wind_relative(job)


def test_concentration_maps_are_rebuilt_once_and_kept(sweep: Path, monkeypatch) -> None:
    """The map is the job's own world (the flipped map's source at y = -12), made in the
    background and kept in the run's cache folder: the next report reads it back."""
    import numpy as np

    import oslkit.session

    jobs = collect(sweep).jobs
    with WorldMaps() as worlds:
        worlds.prefetch(jobs[:2])
        (area, background), (flipped, _) = worlds.get(jobs[0]), worlds.get(jobs[1])
    x, y, c = background
    assert c.shape == (len(y), len(x)) and float(c.max()) > 0
    assert (area.source_y, flipped.source_y) == (12.0, -12.0)
    assert list((Path(jobs[0].value("cache_dir")) / "report_maps").glob("*.npz"))
    monkeypatch.setattr(oslkit.session, "Session", None)  # rebuilding a world would fail now
    with WorldMaps() as worlds:
        again = worlds.get(jobs[0])[1]
    np.testing.assert_array_equal(again[2], np.asarray(c, dtype=np.float32))


# ----------------------------------------------------------------------------- the command
def test_report_command_exit_codes(sweep: Path, tmp_path: Path, capsys, cache_dir: Path) -> None:
    """``python -m oslkit report DIR``: 0 with the report written; bad input is one line on
    stderr and exit status 2 (one real process; the other cases through the same entry,
    oslkit.cli.run_command, in this process)."""
    assert run_command("report", [str(sweep), "--no-maps", "--title", "cli"]) == 0
    out = capsys.readouterr().out
    assert str(sweep / "report.html") in out
    assert (sweep / "report.html").stat().st_size > 10_000
    assert (sweep / "report.md").read_text(encoding="utf-8").startswith("# cli\n")

    proc = subprocess.run([sys.executable, "-m", "oslkit", "report", str(tmp_path / "missing")],
                          env=report_env(cache_dir), capture_output=True, text=True,
                          encoding="utf-8", timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"oslkit report: error: {tmp_path / 'missing'} does not exist"]

    # the same code path in-process: a file, a folder without runs
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    empty = tmp_path / "empty"
    (empty / "sub").mkdir(parents=True)
    for bad, says in ((a_file, "is not a folder"), (empty, "holds no runs")):
        capsys.readouterr()
        assert run_command("report", [str(bad)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and says in err and "Traceback" not in err
    with pytest.raises(ReportError):
        collect(empty)

