"""A training run killed with SIGKILL resumes from its last checkpoint."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from oslkit_plugins.dqn.checkpoint import load_checkpoint

INTERVAL = 8
SETTINGS = ["+experiment=train_dqn", "task.n_envs=4", "task.batch_size=16", "task.buffer_size=2000",
            "task.learning_starts=64", "task.gradient_steps=1", "task.device=cpu",
            f"task.checkpoint_every={INTERVAL}", "task.curve_every=4", "task.snapshots=[]",
            "episode.time_limit_s=60", "output.progress=false"]


def _train(ckpt: Path, run: Path, cache_dir: Path, episodes: int,
           env: dict[str, str]) -> subprocess.Popen:
    argv = [sys.executable, "-m", "oslkit", *SETTINGS, f"task.episodes={episodes}",
            f"task.checkpoint_dir={ckpt}", f"hydra.run.dir={run}", f"cache_dir={cache_dir}"]
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.slow  # the atomic save itself: tests/dqn/test_checkpoint.py
def test_sigkill_then_resume(tmp_path, cache_dir, cli_environ):
    ckpt = tmp_path / "ckpt"
    latest = ckpt / "checkpoint.pt"
    proc = _train(ckpt, tmp_path / "run1", cache_dir, episodes=100_000,
                  env=cli_environ)
    try:
        deadline = time.monotonic() + 240
        seen = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if latest.exists():
                seen = load_checkpoint(latest)["counters"]["episodes"]
                if seen >= 2 * INTERVAL:
                    break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert seen >= 2 * INTERVAL, "no checkpoint appeared in time"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    # what survived the kill is a complete checkpoint, at least as far as the one we saw
    killed = load_checkpoint(latest)
    done = killed["counters"]["episodes"]
    assert done >= seen
    assert len(killed["episode_log"]) == done
    assert not [p for p in ckpt.iterdir() if p.name.endswith(".tmp")]

    target = done + INTERVAL
    again = _train(ckpt, tmp_path / "run2", cache_dir, episodes=target, env=cli_environ)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err[-2000:]
    assert f"resumed from {latest}: {done} episodes" in err + out
    final = load_checkpoint(latest)
    k = final["counters"]
    # the counter went on from the checkpoint, not from zero, and reached the target
    assert target <= k["episodes"] < target + 4
    assert k["env_steps"] > killed["counters"]["env_steps"]
    assert k["gradient_steps"] > killed["counters"]["gradient_steps"]
    log = final["episode_log"].numpy()
    assert len(log) == k["episodes"]
    np.testing.assert_array_equal(log[:done], killed["episode_log"].numpy())
    # the curve covers the whole run, the killed part included
    rows = (ckpt / "curve.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == k["episodes"] // 4
    assert (ckpt / f"episodes-{target}.pt").exists()
    assert not torch.equal(final["online"]["net.0.weight"], killed["online"]["net.0.weight"])
