"""``train_dqn`` through the command line, and the evaluation experiments' train_if_missing."""

from __future__ import annotations

import csv
import json

import pytest

from oslkit.errors import ConfigError

from oslkit_plugins.dqn.checkpoint import load_checkpoint

TINY = ["task.n_envs=4", "task.batch_size=16", "task.buffer_size=1000", "task.learning_starts=32",
        "task.gradient_steps=1", "task.device=cpu", "task.curve_every=2",
        "episode.time_limit_s=40"]


def test_train_task_writes_checkpoint_curve_and_summary(run_cli, tmp_path):
    ckpt, run = tmp_path / "ck", tmp_path / "run"
    code, out, err = run_cli("+experiment=train_dqn", "task.episodes=6", "task.snapshots=[4]",
                             *TINY, f"task.checkpoint_dir={ckpt}", f"hydra.run.dir={run}",
                             "output.progress=false")
    assert code == 0, err[-2000:]
    for name in ("checkpoint.pt", "episodes-4.pt", "episodes-6.pt", "curve.csv", "curve.png",
                 "training.json"):
        assert (ckpt / name).exists(), name
    assert (run / "curve.png").exists() and (run / "training.json").exists()
    final = load_checkpoint(ckpt / "checkpoint.pt")
    assert final["counters"]["episodes"] >= 6
    assert 4 <= load_checkpoint(ckpt / "episodes-4.pt")["counters"]["episodes"] < 8
    rows = list(csv.DictReader((ckpt / "curve.csv").open()))
    assert [int(r["episodes"]) for r in rows] == list(range(2, final["counters"]["episodes"] + 1, 2))
    assert all(0 <= float(r["success_rate"]) <= 1 for r in rows)
    summary = json.loads((ckpt / "training.json").read_text())
    assert summary["env_steps"] == final["counters"]["env_steps"] > 0
    assert summary["observation"]["layout"] == "absolute"


def test_bad_training_setting_is_a_clear_error(make_session):
    with pytest.raises(ConfigError, match="task .*observation='polar' is unknown; choose one "
                                          "of: absolute, egocentric"):
        make_session("+experiment=train_dqn", "task.observation=polar")


@pytest.mark.slow  # a DQN experiment's build training its snapshot: tests/test_config.py
def test_evaluation_trains_its_snapshot_once(run_cli, cache_dir, tmp_path):
    overrides = "[" + ",".join(f'"{o}"' for o in TINY) + "]"
    args = ["+experiment=dqn_egocentric_flipped", "policy.episodes=4",
            f"policy.train_overrides={overrides}", "episode.trials=3", "output.progress=false"]
    code, out, err = run_cli(*args, f"hydra.run.dir={tmp_path / 'a'}")
    assert code == 0, err[-2000:]
    assert "training it" in err + out
    snaps = list((cache_dir / "dqn").glob("train_dqn_egocentric-*/episodes-4.pt"))
    assert len(snaps) == 1
    data = load_checkpoint(snaps[0])
    assert data["observation"]["layout"] == "egocentric"
    assert data["trained_on"]["plume_source"]["flip"] is False  # trained on the original map
    assert (tmp_path / "a" / "summary.csv").exists()
    code, out, err = run_cli(*args, f"hydra.run.dir={tmp_path / 'b'}")
    assert code == 0 and "training it" not in err + out  # the snapshot is reused
