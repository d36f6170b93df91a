"""``python -m oslkit reproduce`` (the seed paper's plugin, oslkit.reproduce's machinery): the
paper's rows as configs with its labels and trials, the simulation rows at the pace the paper's
numbers imply, rows that share a job run once, Table 6's five fixed starts (more per start as an
option), the LLM's overrides kept to the LLM rows, a broken paper refused before anything runs,
and ``--resume``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from oslkit.reproduce import llm_only, main, rows

PAPER = "pkg://oslkit.seed_paper"
SCRIPTED = ["llm_backend=scripted", "llm_backend.mode=threshold"]


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def pm():
    from oslkit.plugins import make_plugin_manager

    return make_plugin_manager()


def _compose(row: str, pm, *more: str):
    from oslkit.app import compose

    return compose([f"+row={row}", *more], pm=pm)


def test_every_row_is_its_experiment_with_the_papers_trials(pm):
    found = rows(PAPER)
    assert {r.table for r in found} == {2, 3, 4, 5, 6}
    assert len(found) == 30 and len({r.id for r in found}) == 30
    experiments = Path(__file__).parents[1] / "conf" / "experiment"
    assert all((experiments / f"{r.experiment}.yaml").is_file() for r in found)
    for rid, experiment, kind in (("t2_original_5shot", "original_5shot", "llm"),
                                  ("t5_dqn_3000", "dqn_flipped", "dqn"),
                                  ("t5_llm_nohint", "adaptive_nohint", "llm"),
                                  ("t4_moth", "original_moth", "moth")):
        cfg = _compose(rid, pm)
        assert (cfg.row.id, cfg.experiment, cfg.row.kind) == (rid, experiment, kind)
        assert cfg.row.paper == PAPER and cfg.episode.trials == 10
        assert (cfg.policy.name == "llm") == (kind == "llm")
        # the simulation rows at the paper's pace (conf/row/pace/paper.yaml)
        assert (cfg.motion.speed_mps, cfg.dt_s, cfg.episode.time_limit_s) == (0.21, 0.25, 99)
        assert (cfg.plume_source.frame_dt_s, cfg.plume_source.n_frames) == (0.25, 400)
    dqn = _compose("t5_dqn_3000", pm)
    assert dqn.policy.episodes == 3000 and dqn.plume_source.flip is True
    assert list(dqn.policy.train_overrides) == ["+row/pace=paper"]  # trained at that pace
    assert _compose("t5_llm_nohint", pm).plume_source.flip is True
    assert _compose("t5_llm_nohint", pm).encoder.hint is False


def test_table_6_runs_the_five_fixed_starts_once_each_in_the_arena(pm):
    """Table 6's rows: the arena's own setup (0.1 m/s, 0.08 below the threshold, 120 s, 1 s),
    the five fixed starts and five trials, the paper's five runs; 5-shot too."""
    for rid, k in (("t6_adaptive_hint_5shot", 5), ("t6_hint_only_0shot", 0)):
        cfg = _compose(rid, pm)
        assert cfg.retriever.k == k and cfg.episode.trials == 5 == cfg.row.starts
        assert len(cfg.episode.start.positions) == cfg.row.starts
        assert (cfg.motion.speed_mps, cfg.motion.low_speed_mps, cfg.episode.time_limit_s,
                cfg.dt_s) == (0.1, 0.08, 120, 1.0)
    assert _compose("t6_dqn", pm).policy.episodes == 5000  # as the paper's arena DQN


@pytest.mark.parametrize("row, job", [("t3_adaptive_hint", "t2_original_3shot"),
                                      ("t4_llm", "t3_adaptive_hint"),
                                      ("t2_flipped_0shot", "t5_llm_0shot"),
                                      ("t2_flipped_3shot", "t5_llm")])
def test_rows_that_share_a_job_are_the_same_config(row, job, pm):
    """What makes sharing one job honest: the two rows' configs are the same but for their
    names (the experiment's label and the row block)."""
    def plain(rid):
        data = OmegaConf.to_container(_compose(rid, pm), resolve=True)
        data.pop("row"), data.pop("experiment")
        return data

    assert plain(row) == plain(job)


@pytest.mark.parametrize("override, scoped", [
    ("llm_backend=litellm", True), ("llm_backend.model=openai/gpt-4o-mini", True),
    ("+retriever.url=http://127.0.0.1:6333", True), ("~encoder.hint", True),
    ("seed=0,1,2", False), ("episode.trials=3", False), ("hydra/launcher=joblib", False),
    ("policy.threshold=2", False),
])
def test_which_overrides_go_to_the_llm_rows_alone(override, scoped):
    assert llm_only(override) is scoped


def test_listing_and_bad_options(run_cli, capsys):
    status, out, err = run_cli("reproduce", "--list", cache=False)
    assert status == 0, err
    listed = {line.split()[0]: line for line in out.strip().splitlines()}
    assert list(listed) == [r.id for r in rows(PAPER)]  # the paper's order
    # each row says what sets it apart from the rows that share its experiment
    assert listed["t4_dqn_3000"].endswith(
        "+experiment=dqn_original +row/pace=paper policy.episodes=3000 "
        "policy.train_overrides=[+row/pace=paper]")
    assert listed["t6_hint_only_0shot"].endswith(
        "+experiment=arena_hint_only retriever.k=0  [ours]")
    assert listed["t4_moth"].endswith("+experiment=original_moth +row/pace=paper")
    assert listed["t4_llm"].endswith("[one job with t2_original_3shot]")
    assert "Table 4  (LLM) Adaptive-Hint (3-shot)" in listed["t4_llm"]
    for args, words in ((["--tables", "9"], "--tables: no table 9; the tables are 2, 3, 4, 5, 6"),
                        (["--rows", "t4_mouth"], "--rows: no row t4_mouth"),
                        (["--trials", "0"], "--trials must be at least 1"),
                        (["--per-start", "0"], "--per-start must be at least 1"),
                        (["--resume", "nowhere"], "--resume nowhere: no such folder"),
                        (["--resume", "x", "--trials", "3"], "--resume DIR runs the sweep")):
        assert main(args, paper=PAPER) == 2, args
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err


def _dry(capsys, *args: str) -> list[str]:
    assert main(["--dry-run", "--out", "s", *args], paper=PAPER) == 0
    return capsys.readouterr().out.strip().splitlines()


def test_a_shared_job_runs_once_and_table_6_takes_trials_per_start(capsys):
    (line,) = _dry(capsys, "--rows", "t4_llm,t3_adaptive_hint,t2_original_3shot")
    assert " +row=t2_original_3shot " in line and "episode.trials" not in line
    # every row its own trials (10; Table 6's five runs); --trials for all; --per-start for
    # the rows with fixed starts, which it wins over
    lines = _dry(capsys, "--tables", "4,6")
    assert len(lines) == 2 and not any("episode.trials" in line for line in lines)
    lines = _dry(capsys, "--tables", "4,6", "--trials", "3", "--per-start", "2")
    runs = {(line.split("+row=")[1].split()[0], next(
        (w for w in line.split() if w.startswith("episode.trials=")), None)) for line in lines}
    assert runs == {
        ("t2_original_3shot", "episode.trials=3"),
        ("t6_adaptive_hint_0shot,t6_adaptive_hint_3shot,t6_adaptive_hint_5shot,"
         "t6_adaptive_nohint_0shot,t6_adaptive_nohint_3shot,t6_hint_only_3shot,"
         "t6_hint_only_0shot", "episode.trials=10"),
        ("t4_moth,t4_dqn_1000,t4_dqn_3000,t4_dqn_5000", "episode.trials=3"),
        ("t6_moth,t6_dqn", "episode.trials=10")}
    assert lines[0].split("+row=")[1].startswith(("t2_", "t6_a"))  # the LLM rows first
    # the LLM's overrides reach the LLM rows alone
    lines = _dry(capsys, "--tables", "4", "llm_backend=litellm", "seed=0,1")
    assert ["llm_backend=litellm" in line for line in lines] == [True, False]
    assert all("seed=0,1" in line for line in lines)


def test_a_paper_that_does_not_fit_is_refused_before_anything_runs(tmp_path, capsys):
    import shutil

    import oslkit.seed_paper as seed

    paper = tmp_path / "paper"
    shutil.copytree(Path(seed.__file__).parent, paper,
                    ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    data = yaml.safe_load((paper / "paper_tables.yaml").read_text())
    data["tables"][2]["rows"][1].pop("td_m")
    (paper / "paper_tables.yaml").write_text(yaml.safe_dump(data))
    assert main(["--rows", "t4_moth", "--out", str(tmp_path / "sweep")], paper=str(paper)) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        f"oslkit reproduce: error: {paper}/paper_tables.yaml: table 4, row 2 (Moth-inspired "
        "method): td_m is missing"]
    assert not (tmp_path / "sweep").exists()


_SCENARIO = ("Frame {f}: the robot is at position ({x}, {y}). The odor concentration at the "
             "robot is {c:.2f}. The wind speed is 0.50 m/s and the wind blows toward {d} degrees.")


def test_the_arena_memory_serves_five_experiences(run_cli, tmp_path):
    """Table 6's Adaptive-Hint 5-shot (the paper's row our earlier reading lacked): the arena
    LLM row retrieves five experiences per decision (a small memory written here with the
    hashing embedder; the scripted backend answers)."""
    from oslkit.types import Experience
    from oslkit_plugins.memory import StoreConfig, open_store

    with open_store(StoreConfig(path=str(tmp_path / "memory"), embedder="hashing")) as store:
        store.add([Experience(_SCENARIO.format(f=i, x=300 + 20 * i, y=(-1) ** i * 10 * i,
                                               c=[40.0, 3.0][i % 2], d=(9 * i) % 360),
                              f"Response to user:#### {i % 2}", i % 2, {"step": i})
                   for i in range(12)])
    status, out, err = run_cli(
        "+row=t6_adaptive_hint_5shot", *SCRIPTED, "retriever.embedder=hashing",
        "~retriever.embedder_options.threads", f"retriever.path={tmp_path / 'memory'}",
        "episode.trials=1", "episode.time_limit_s=8", "episode.decision_period_steps=1",
        "output.progress=false", "output.plot=false", f"hydra.run.dir={tmp_path / 'run'}")
    assert status == 0, err[-3000:]
    records = [json.loads(line) for line in
               (tmp_path / "run" / "decisions.jsonl").read_text().splitlines()]
    assert records and all(len(r["retrieved"]) == 5 for r in records)


@pytest.mark.slow  # three rows and a resume: ~80 s
def test_a_reproduction_writes_its_rows_and_report_and_resumes(run_cli, tmp_path):
    status, out, err = run_cli("reproduce", "--rows", "t4_moth,t5_moth,t4_llm", "--trials", "2",
                               "--out", "sweep", "output.progress=false", *SCRIPTED,
                               timeout=900)
    assert status == 0, err[-3000:]
    sweep = tmp_path / "sweep"
    jobs = {p.name for p in sweep.iterdir() if p.is_dir() and p.name.endswith("_s0")}
    assert jobs == {"t4_moth_s0", "t5_moth_s0", "t2_original_3shot_s0"}  # t4_llm's job
    for job in jobs:
        assert len(read_rows(sweep / job / "trials.csv")) == 2
    # the LLM's overrides reached the LLM row only
    llm = OmegaConf.load(sweep / "t2_original_3shot_s0" / "config.yaml")
    assert llm.llm_backend.name == "scripted"
    assert OmegaConf.load(sweep / "t4_moth_s0" / "config.yaml").llm_backend.name == "none"
    assert len(read_rows(sweep / "sweep_summary.csv")) == 3
    report = (sweep / "report.md").read_text(encoding="utf-8")
    assert "## Table 4" in report and "## Table 5" in report and "## Table 3" in report
    assert (sweep / "report.html").stat().st_size > 10_000
    ours = read_rows(sweep / "t5_moth_s0" / "summary.csv")[0]
    assert f"{ours['successes']}/2" in report

    # a job stopped half way (no summary): --resume runs it again, leaves the finished ones
    finished = (sweep / "t4_moth_s0" / "trials.csv").stat().st_mtime_ns
    (sweep / "t5_moth_s0" / "summary.csv").unlink()
    status, out, err = run_cli("reproduce", "--resume", "sweep", cache=False, timeout=900)
    assert status == 0, err[-3000:]
    assert (sweep / "t4_moth_s0" / "trials.csv").stat().st_mtime_ns == finished
    assert (sweep / ".stopped" / "t5_moth_s0.1" / "trials.csv").exists()
    assert read_rows(sweep / "t5_moth_s0" / "summary.csv")[0]["trials"] == "2"
    assert read_rows(sweep / "t5_moth_s0" / "summary.csv")[0] == ours


@pytest.mark.slow
def test_every_table_reproduces_with_the_scripted_llm(run_cli, tmp_path):
    """The whole reproduction, 2 trials a row (Table 6: its five runs), the scripted LLM: every
    job's folder and every table in the report (the DQN snapshots are trained into the test
    cache: minutes)."""
    status, out, err = run_cli("reproduce", "--trials", "2", "--per-start", "1", "--out",
                               "sweep", "output.progress=false", *SCRIPTED, timeout=3000)
    assert status == 0, err[-3000:]
    sweep = tmp_path / "sweep"
    done = {p.name for p in sweep.iterdir() if p.is_dir() and (p / "summary.csv").exists()}
    paper_rows = rows(PAPER)
    assert done == {f"{r.id}_s0" for r in paper_rows if not r.same_job_as}
    report = (sweep / "report.md").read_text(encoding="utf-8")
    for table in (2, 3, 4, 5, 6):
        assert f"## Table {table}" in report
    assert "not run" not in report.split("## Table 2")[1].split("## Jobs")[0]
