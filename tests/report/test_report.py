"""The report of run and sweep folders (oslkit.report): its tables hold the job folders'
summary.csv numbers beside the paper's data file, row for row in the paper's order and with its
labels; the rows we add, the rows that share a job and the real robot's rows are marked and kept
apart; an interrupted sweep rebuilds with the paper's numbers for the rows not run; a data file
that does not fit its row configs is one error naming the row (exit 2)."""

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
from oslkit.report import ReportError, build_report, collect, load_paper
from oslkit.report.figures import WorldMaps, panel_for
from oslkit.report.model import INSIDE, OUTSIDE

from _reportruns import (MOTH_TRIALS, PAPER, copy_paper, md_tables as _md_tables, paper_data,
                         point_jobs, report_env, set_row)
from _reportruns import paper_cells as _paper_cells, published as _published
from _reportruns import section as _section

MOTH = "Moth-inspired method"
LLM_T5 = "(LLM) Adaptive-Hint (3-shot)"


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
def test_tables_hold_the_summary_csv_numbers_beside_the_papers(sweep: Path) -> None:
    paths = build_report(sweep)
    assert paths.md == sweep / "report.md" and paths.html == sweep / "report.html"
    text = paths.md.read_text(encoding="utf-8")
    tables = _md_tables(text)
    data = paper_data()
    moth = next(r for r in _section(tables, 4) if r["row"] == MOTH)
    assert moth["job"].startswith("0: original_moth")
    _check_cells(moth, _summary(sweep / "0"))
    assert (moth["paper SR"], moth["paper TD (m)"], moth["paper ST (s)"]) == _paper_cells(
        dict(_published(data, 4))[MOTH])
    flipped = next(r for r in _section(tables, 5) if r["row"] == MOTH)
    _check_cells(flipped, _summary(sweep / "1"))
    assert flipped["paper SR"] == "7/10 = 0.70" and flipped["paper TD (m)"] == "3.85"
    # the LLM job is Table 5's Adaptive-Hint 3-shot row and, beyond the paper, Table 2's
    # "3-shot, flipped map" (a row of ours: no paper column)
    five = next(r for r in _section(tables, 5) if r["row"] == LLM_T5)
    assert five["job"].startswith("2: flipped_3shot")
    _check_cells(five, _summary(sweep / "2"))
    assert "fallback" in five["notes"] and five["paper SR"] == "8/10 = 0.80"
    beyond = next(r for r in _section(tables, 2) if r["row"] == "3-shot, flipped map")
    assert beyond["job"].startswith("2: flipped_3shot") and "paper SR" not in beyond
    assert "not in the paper: the paper's Table 2 has the original map only" in beyond["notes"]
    assert "the same job as Table 5's \"(LLM) Adaptive-Hint (3-shot)\"" in beyond["notes"]
    assert "### Beyond the paper: the same memory levels on the flipped map" in text
    # the paper's own Table 2 rows come first, with its numbers, though not run here
    two = _section(tables, 2)
    assert [r["row"] for r in two[:3]] == ["0-shot", "3-shot", "5-shot"]
    for (label, published), row in zip(_published(data, 2), two[:3]):
        assert row["SR [95% CI]"] == "not run"
        assert (row["paper SR"], row["paper TD (m)"], row["paper ST (s)"]) == _paper_cells(
            published)
    # every row of Table 4, in the paper's order, with the paper's labels
    assert [r["row"] for r in _section(tables, 4)] == [x for x, _ in _published(data, 4)]
    dqn = next(r for r in _section(tables, 4) if r["row"] == "DQN, 1000 training episodes")
    assert dqn["SR [95% CI]"] == "not run" and dqn["paper SR"] == "8/10 = 0.80"
    assert "SmolLM2-135M" in text and "llm_backend=scripted" in text
    assert "report_files/success_rates.png" in text
    for png in ("success_rates.png", "trajectories_table-4.png", "trajectories_table-5.png"):
        assert (sweep / "report_files" / png).stat().st_size > 5000
    assert not list(sweep.glob(".report*.tmp"))  # written atomically, nothing left over


def test_the_report_says_where_the_papers_numbers_come_from(sweep: Path) -> None:
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    assert text.index("## The paper's claims") < text.index("## What was run")
    facts = text.split("## What was run")[1].split("\n## ")[0]
    assert f"read from {PAPER}/paper_tables.yaml" in facts
    assert paper_data()["source"] in facts
    for note in paper_data()["notes"]:  # the data file's notes, as they are
        assert f"The paper's data file notes: {note}" in facts


def test_a_partial_sweep_shows_every_published_row(sweep: Path) -> None:
    """A reproduction started with every row (its reproduce.yaml) of which three jobs ran:
    every table is there, every published row with the data file's numbers, and the rows
    without a job say "not run"."""
    paper = load_paper(PAPER)
    (sweep / "reproduce.yaml").write_text(yaml.safe_dump(
        {"paper": PAPER, "rows": list(paper.rows), "trials": None, "overrides": []}))
    tables = _md_tables(build_report(sweep, maps=False).md.read_text(encoding="utf-8"))
    data = paper_data()
    for number in (2, 3, 4, 5, 6):
        rows = [r for r in _section(tables, number) if "paper SR" in r]
        trials = 5 if number == 6 else None
        assert [r["row"] for r in rows] == [x for x, _ in _published(data, number)]
        for (label, published), row in zip(_published(data, number), rows):
            assert (row["paper SR"], row["paper TD (m)"], row["paper ST (s)"]) == _paper_cells(
                published, trials), (number, label)
            if row["job"] == "—":
                assert row["SR [95% CI]"] == "not run" and row["TD (m)"] == "—"
    # Table 6: the paper's six rows (5-shot included), then ours, marked
    six = _section(tables, 6)
    assert [r["row"] for r in six] == [
        "Adaptive-Hint, 0-shot", "Adaptive-Hint, 3-shot", "Adaptive-Hint, 5-shot",
        "Adaptive-No Hint, 0-shot", "Adaptive-No Hint, 3-shot", "Hint Only, 3-shot",
        "Hint Only, 0-shot", MOTH, "DQN, 5000 training episodes"]
    assert all("not in the paper:" in r["notes"] for r in six[6:])
    # Table 5: the paper's three LLM rows
    assert [r["row"] for r in _section(tables, 5)][:3] == [
        "(LLM) Adaptive-Hint (0-shot)", LLM_T5, "(LLM) Adaptive-No Hint (3-shot)"]


def test_wilson_intervals_are_the_runs(sweep: Path) -> None:
    """Each job's interval is the 95 % Wilson interval of its own successes and trials."""
    for job in collect(sweep).jobs:
        s = job.summary
        assert (s.success_ci_low, s.success_ci_high) == pytest.approx(
            wilson_interval(s.successes, s.trials), abs=1e-12)


def test_the_paper_column_reads_the_papers_data_file(sweep: Path, tmp_path: Path) -> None:
    """A copy of the paper with other numbers (a paper of its own, in a folder): they are shown,
    and a published SR outside our interval is marked (one inside is not)."""
    fake = copy_paper(tmp_path / "paper")
    data = yaml.safe_load((fake / "paper_tables.yaml").read_text(encoding="utf-8"))
    ours = {name: _summary(sweep / name) for name in ("0", "1")}
    low = float(ours["0"]["success_ci_low"])
    far = [0, 10] if low > 0 else [10, 10]  # outside our interval
    k1 = int(ours["1"]["successes"])
    for table in data["tables"]:
        for row in table["rows"]:
            if row.get("algorithm") == "Moth-inspired method" and table["id"] == 4:
                row.update(sr=far, td_m=9.87, st_s=432.1)
            if row.get("algorithm") == "Moth-inspired method" and table["id"] == 5:
                row.update(sr=[k1, MOTH_TRIALS], td_m=1.5, st_s=60.0)  # our own rate: inside
    (fake / "paper_tables.yaml").write_text(yaml.safe_dump(data, allow_unicode=True),
                                            encoding="utf-8")
    point_jobs(sweep, fake)
    paths = build_report(sweep, title="another paper", maps=False)
    text = paths.md.read_text(encoding="utf-8")
    assert text.startswith("# another paper")
    tables = _md_tables(text)
    four = next(r for r in _section(tables, 4) if r["row"] == MOTH)
    assert (four["paper SR"], four["paper TD (m)"], four["paper ST (s)"]) == (
        f"{far[0]}/10 = {far[0] / 10:.2f}", "9.87", "432.1")
    assert four["paper SR in our CI"] == OUTSIDE
    five = next(r for r in _section(tables, 5) if r["row"] == MOTH)
    assert five["paper SR"] == f"{k1}/{MOTH_TRIALS} = {k1 / MOTH_TRIALS:.2f}"
    assert five["paper SR in our CI"] == INSIDE
    assert f"read from {fake}/paper_tables.yaml" in text
    html = paths.html.read_text(encoding="utf-8")
    assert len(re.findall(r'<tr class="outside[ "]', html)) == 1


def test_seeds_of_one_row_are_pooled(sweep: Path, cache_dir: Path) -> None:
    """A second seed of the original-map moth row (a real run, as ``seed=0,1`` makes): Table
    4's moth row lists both jobs and a pooled row of their 2 × 6 trials, with the Wilson
    interval of the summed successes and the mean and sd over all the trials."""
    done = subprocess.run(
        [sys.executable, "-m", "oslkit", "+row=t4_moth",
         f"episode.trials={MOTH_TRIALS}", "seed=1", f"cache_dir={cache_dir}",
         "output.progress=false", "output.plot=false", f"hydra.run.dir={sweep / '3'}"],
        cwd=sweep, env=report_env(cache_dir), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    paths = build_report(sweep, maps=False)
    four = [r for r in _section(_md_tables(paths.md.read_text(encoding="utf-8")), 4)
            if r["row"] == MOTH]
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
    assert re.search(r'<tr class="group-paper pooled" data-group="paper" data-pooled="0 3" '
                     r'data-table="4" data-row="Moth-inspired method"', html)
    # the flipped map's moth job is another row: not pooled with anything
    assert [r["job"].split(":")[0] for r in _section(_md_tables(
        paths.md.read_text(encoding="utf-8")), 5) if r["row"] == MOTH] == ["1"]


# ----------------------------------------------------------------------------- shared jobs
def test_rows_that_share_a_job_say_so(sweep: Path) -> None:
    """One job of row t4_llm (a stand-in: job 2's folder) is Table 4's LLM row, Table 3's
    Adaptive-Hint (which Table 4 repeats: the same numbers in the paper) and Table 2's 3-shot
    (a separate run in the paper, the same config here): three rows, one job, each saying so."""
    shutil.copytree(sweep / "2", sweep / "3")
    set_row(sweep / "3", "t4_llm", plume_source__flip=False)
    tables = _md_tables(build_report(sweep, maps=False).md.read_text(encoding="utf-8"))
    rows = {n: next(r for r in _section(tables, n) if r["row"] == label)
            for n, label in ((2, "3-shot"), (3, "Adaptive-Hint"), (4, LLM_T5))}
    assert {r["job"].split(":")[0] for r in rows.values()} == {"3"}
    assert "the paper repeats Table 3's \"Adaptive-Hint\" here (the same numbers: 10/10 = 1.00, " \
           "1.93 m, 13.5 s)" in rows[4]["notes"]
    assert ("the paper ran this setting again for Table 2's \"3-shot\" (separate runs: 10/10 = "
            "1.00, 2.19 m, 14.5 s there, 10/10 = 1.00, 1.93 m, 13.5 s here); ours is one job"
            in rows[3]["notes"])
    assert "its job is also Table 3's \"Adaptive-Hint\", Table 4's" in rows[2]["notes"]
    assert rows[2]["paper TD (m)"] == "2.19" and rows[3]["paper TD (m)"] == "1.93"


# ----------------------------------------------------------------------------- Table 6
def test_table_6_is_the_twin_beside_the_real_robot_and_robot_rows_stay_apart(
        sweep: Path) -> None:
    """A twin's job and a robot's job (+setup=turtlebot3: a ROS platform) of Table 6's rows
    (stand-ins: copies of job 0): the heading says what is compared, the robot's rows are a
    group of their own, and the claims and units read the twin's only."""
    for name, row, robot in (("6a", "t6_moth", False), ("6b", "t6_moth", True),
                             ("6c", "t6_adaptive_hint_0shot", True)):
        shutil.copytree(sweep / "0", sweep / name)
        extra = {"platform__name": "ros", "hardware": {"ros": 1}} if robot else {}
        set_row(sweep / name, row, **extra)
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    heading = next(line for line in text.splitlines() if line.startswith("## Table 6:"))
    assert "simulated twin" in heading and "real robot" in heading
    six = text.split(heading)[1].split("\n## ")[0]
    ours, robot = six.split("### Rows of ours")[1], six.split("### On the real robot")[1]
    assert six.index("### Rows of ours") < six.index("### On the real robot")
    assert "| 6a: " in ours.split("### On the real robot")[0]
    assert "| 6b: " in robot and "| 6c: " in robot and "| 6b: " not in six.split("### ")[0]
    robot_rows = [r for r in _section(_md_tables(text), 6) if r["job"].startswith("6c:")]
    assert robot_rows[0]["paper SR"] == "4/5 = 0.80"  # Adaptive-Hint 0-shot: 0.8 of 5 runs
    # the units are the twin's (and the paper's for every published row): not the robot's
    units = [u for u in _md_tables(text)["Speed, time step and time limit"] if u["table"] == "6"]
    assert [u["row"] for u in units] == [x for x, _ in _published(paper_data(), 6)] + [MOTH]
    assert {u["ran with"] for u in units[:6]} == {"not run"}
    assert units[6]["ran with"].startswith("v ")


# ----------------------------------------------------------------------------- speed, limits
def test_units_show_what_each_row_ran_with_beside_what_the_paper_implies(sweep: Path) -> None:
    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    units = {(u["table"], u["row"]): u for u in _md_tables(text)["Speed, time step and time limit"]}
    data = dict(_published(paper_data(), 4))[MOTH]
    moth = units[("4", MOTH)]
    config = yaml.safe_load((sweep / "0" / "config.yaml").read_text(encoding="utf-8"))
    assert moth["ran with"] == (f"v {config['motion']['speed_mps']:g} m/s adaptive · dt "
                                f"{config['dt_s']:g} s · limit "
                                f"{config['episode']['time_limit_s']:g} s")
    assert moth["paper's average speed (TD / ST)"] == (
        f"{data['td_m']:g} m / {data['st_s']:g} s = {data['td_m'] / data['st_s']:.3f} m/s")
    s = _summary(sweep / "0")
    td, st = float(s["distance_m_mean"]), float(s["time_s_mean"])
    assert moth["our average speed (TD / ST)"] == f"{td:.2f} m / {st:.1f} s = {td / st:.3f} m/s"
    # the time limit: the st_s of Table 5's rows that failed every trial
    failed = {r["st_s"] for _, r in _published(paper_data(), 5) if r["sr"][0] == 0}
    assert failed == {99} and moth["paper's time limit"] == "99 s"
    assert re.search(r"Tables [\d, ]*4, 5: 99 s — the rows that found the source in none of "
                     r"their trials list that search time \(Table 5's \"DQN, 1000 training "
                     r"episodes\": 0/10, 99 s; ", text)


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
    row = next(r for r in _section(tables, 5) if r["row"] == MOTH)
    kept = list(csv.DictReader(lines[:3]))
    k = sum(r["outcome"] == "success" for r in kept)
    lo, hi = wilson_interval(k, 2)
    assert row["SR [95% CI]"] == f"{k}/2 = {k / 2:.2f} [{lo:.2f}, {hi:.2f}]"
    assert "incomplete: 2 of" in row["notes"] and row["paper SR"] == "7/10 = 0.70"
    # the finished job's row is unchanged
    _check_cells(next(r for r in _section(tables, 4) if r["row"] == MOTH), _summary(sweep / "0"))


def test_a_single_run_folder(real_runs: dict[str, Path], tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(real_runs["llm"], run)
    collection = collect(run)
    assert collection.kind == "run" and [j.status for j in collection.jobs] == ["complete"]
    text = build_report(run, maps=False).md.read_text(encoding="utf-8")
    assert "## Decisions" in text and "one run" in text
    _check_cells(next(r for r in _section(_md_tables(text), 5) if r["row"] == LLM_T5),
                 _summary(run))


def test_a_folder_of_no_row_has_no_paper_column(real_runs: dict[str, Path],
                                                tmp_path: Path) -> None:
    """A run that is no row of a paper (a plain experiment) is listed under "Other runs"."""
    run = tmp_path / "run"
    shutil.copytree(real_runs["llm"], run)
    config = yaml.safe_load((run / "config.yaml").read_text(encoding="utf-8"))
    config["row"] = {}
    (run / "config.yaml").write_text(yaml.safe_dump(config), encoding="utf-8")
    text = build_report(run, maps=False).md.read_text(encoding="utf-8")
    assert "## Other runs" in text and "## Table" not in text and "paper SR" not in text
    assert "No job here ran a row of a paper's tables" in text


def test_a_row_job_from_before_rows_named_their_paper_is_the_seed_papers(sweep: Path) -> None:
    """Sweeps made before ``row.paper`` existed hold ``row.id`` alone: their jobs are still the
    seed paper's rows."""
    for config in sweep.glob("*/config.yaml"):
        data = yaml.safe_load(config.read_text(encoding="utf-8"))
        del data["row"]["paper"]
        config.write_text(yaml.safe_dump(data), encoding="utf-8")
    tables = _md_tables(build_report(sweep, maps=False).md.read_text(encoding="utf-8"))
    _check_cells(next(r for r in _section(tables, 4) if r["row"] == MOTH), _summary(sweep / "0"))
    assert not any(title.startswith("Other runs") for title in tables)


# ----------------------------------------------------------------------------- checked data
def _edit(paper: Path, change) -> None:
    data = yaml.safe_load((paper / "paper_tables.yaml").read_text(encoding="utf-8"))
    change(data)
    (paper / "paper_tables.yaml").write_text(yaml.safe_dump(data, allow_unicode=True),
                                             encoding="utf-8")


def _table(data: dict, number: int) -> dict:
    return next(t for t in data["tables"] if t["id"] == number)


@pytest.mark.parametrize("change, says", [
    (lambda d: _table(d, 4)["rows"][2].pop("st_s"),
     "table 4, row 3 (DQN, 1000 training episodes): st_s is missing"),
    (lambda d: _table(d, 3)["rows"][1].update(sr="8 of 10"),
     "table 3, row 2 (Adaptive-No Hint): sr must be [successes, trials]"),
    (lambda d: _table(d, 5)["rows"][0].update(td_m="2.53 m"),
     "table 5, row 1 ((LLM) Adaptive-Hint (0-shot)): td_m must be a number, got '2.53 m'"),
    (lambda d: _table(d, 6)["rows"][0].update(sr_fraction=0.7),
     "table 6, row 1 (Adaptive-Hint, 0-shot): sr_fraction 0.7 of 5 runs is not a whole number"),
    (lambda d: d["tables"].append({"id": 7, "about": "x", "columns": ["algorithm", "sr"],
                                   "rows": [{"algorithm": "A", "sr": [1, 2]}]}),
     "table 7 is unknown here: no row config belongs to it"),
    (lambda d: _table(d, 4)["rows"][4].update(training_episodes=7000),
     "table 4, row 5 (DQN, 7000 training episodes): no row config has this label"),
])
def test_a_data_file_that_does_not_fit_is_one_error_naming_the_row(
        change, says, sweep: Path, tmp_path: Path, capsys) -> None:
    paper = copy_paper(tmp_path / "paper")
    _edit(paper, change)
    with pytest.raises(ReportError, match=re.escape(says)):
        load_paper(paper, cache=False)
    assert run_command("report", [str(sweep), "--no-maps", "--paper", str(paper)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and says in err and "Traceback" not in err


def test_a_row_config_the_paper_does_not_have_is_an_error(tmp_path: Path) -> None:
    paper = copy_paper(tmp_path / "paper")
    path = paper / "rows" / "t6_moth.yaml"
    path.write_text(path.read_text().replace("  ours: the paper's Table 6 has no moth row\n", ""))
    with pytest.raises(ReportError, match=re.escape(
            "row config t6_moth (Table 6): its label 'Moth-inspired method' matches no row of "
            "the paper's Table 6")):
        load_paper(paper, cache=False)


# ----------------------------------------------------------------------------- figures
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

    # the same code path in-process: a file, a folder without runs, no such paper
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    empty = tmp_path / "empty"
    (empty / "sub").mkdir(parents=True)
    for args, says in (([str(a_file)], "is not a folder"), ([str(empty)], "holds no runs"),
                       ([str(sweep), "--paper", str(tmp_path / "nopaper")], "no such folder")):
        capsys.readouterr()
        assert run_command("report", args) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and says in err and "Traceback" not in err
    with pytest.raises(ReportError):
        collect(empty)
