"""``python -m oslkit reproduce``: the paper's table rows as configs, one multirun over them into
one folder with its report, the LLM's overrides kept to the LLM rows, and ``--resume``."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from oslkit.reproduce import llm_only, rows

SCRIPTED = ["llm_backend=scripted", "llm_backend.mode=threshold"]


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_every_row_is_its_experiment_with_the_papers_ten_trials():
    from oslkit.app import compose
    from oslkit.plugins import make_plugin_manager

    found = rows()
    assert {r.table for r in found} == {2, 3, 4, 5, 6}
    assert len(found) == 27 and len({r.id for r in found}) == 27
    experiments = Path(__file__).parents[1] / "conf" / "experiment"
    assert all((experiments / f"{r.experiment}.yaml").is_file() for r in found)
    pm = make_plugin_manager()
    for rid, experiment, kind in (("t2_original_5shot", "original_5shot", "llm"),
                                  ("t5_dqn_3000", "dqn_flipped", "dqn"),
                                  ("t6_hint_only_0shot", "arena_hint_only", "llm"),
                                  ("t4_moth", "original_moth", "moth")):
        cfg = compose([f"+row={rid}"], pm=pm)
        assert (cfg.row.id, cfg.experiment, cfg.row.kind) == (rid, experiment, kind)
        assert cfg.episode.trials == 10
        assert (cfg.policy.name == "llm") == (kind == "llm")
    assert compose(["+row=t5_dqn_3000"], pm=pm).policy.episodes == 3000
    assert compose(["+row=t5_dqn_3000"], pm=pm).plume_source.flip is True
    assert compose(["+row=t6_hint_only_0shot"], pm=pm).retriever.k == 0


@pytest.mark.parametrize("override, scoped", [
    ("llm_backend=litellm", True), ("llm_backend.model=openai/gpt-4o-mini", True),
    ("+retriever.url=http://127.0.0.1:6333", True), ("~encoder.hint", True),
    ("seed=0,1,2", False), ("episode.trials=3", False), ("hydra/launcher=joblib", False),
    ("policy.threshold=2", False),
])
def test_which_overrides_go_to_the_llm_rows_alone(override, scoped):
    assert llm_only(override) is scoped


def test_listing_and_bad_options(run_cli, capsys):
    from oslkit.reproduce import main

    status, out, err = run_cli("reproduce", "--list", cache=False)
    assert status == 0, err
    assert len(out.strip().splitlines()) == 27 and "t4_dqn_3000" in out
    # each row says what sets it apart from the rows that share its experiment
    listed = {line.split()[0]: line for line in out.strip().splitlines()}
    assert listed["t4_dqn_3000"].endswith("+experiment=dqn_original policy.episodes=3000")
    assert listed["t6_hint_only_0shot"].endswith("+experiment=arena_hint_only retriever.k=0")
    assert listed["t4_moth"].endswith("+experiment=original_moth")  # the trial count is not
    for args, words in ((["--tables", "9"], "--tables: no table 9; the tables are 2, 3, 4, 5, 6"),
                        (["--rows", "t4_mouth"], "--rows: no row t4_mouth"),
                        (["--trials", "0"], "--trials must be at least 1"),
                        (["--resume", "nowhere"], "--resume nowhere: no such folder"),
                        (["--resume", "x", "--trials", "3"], "--resume DIR runs the sweep")):
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.slow  # three rows and a resume: ~80 s
def test_a_reproduction_writes_its_rows_and_report_and_resumes(run_cli, tmp_path):
    status, out, err = run_cli("reproduce", "--rows", "t4_moth,t5_moth,t4_llm", "--trials", "2",
                               "--out", "sweep", "output.progress=false", *SCRIPTED,
                               timeout=900)
    assert status == 0, err[-3000:]
    sweep = tmp_path / "sweep"
    jobs = {p.name for p in sweep.iterdir() if p.is_dir() and p.name.endswith("_s0")}
    assert jobs == {"t4_moth_s0", "t5_moth_s0", "t4_llm_s0"}
    for job in jobs:
        assert len(read_rows(sweep / job / "trials.csv")) == 2
    # the LLM's overrides reached the LLM row only
    assert OmegaConf.load(sweep / "t4_llm_s0" / "config.yaml").llm_backend.name == "scripted"
    assert OmegaConf.load(sweep / "t4_moth_s0" / "config.yaml").llm_backend.name == "none"
    assert len(read_rows(sweep / "sweep_summary.csv")) == 3
    report = (sweep / "report.md").read_text(encoding="utf-8")
    assert "## Table 4" in report and "## Table 5" in report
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
    """The whole reproduction, 2 trials a row, the scripted LLM: every row's folder and every
    table in the report (the DQN snapshots are trained into the test cache: minutes)."""
    status, out, err = run_cli("reproduce", "--trials", "2", "--out", "sweep",
                               "output.progress=false", *SCRIPTED, timeout=3000)
    assert status == 0, err[-3000:]
    sweep = tmp_path / "sweep"
    done = {p.name for p in sweep.iterdir() if p.is_dir() and (p / "summary.csv").exists()}
    assert done == {f"{r.id}_s0" for r in rows()}
    report = (sweep / "report.md").read_text(encoding="utf-8")
    for table in (2, 3, 4, 5, 6):
        assert f"## Table {table}" in report
