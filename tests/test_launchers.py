"""Sweeps through Hydra's launcher plugins (the ``cluster`` extra): joblib, submitit_local, Ray.

One small sweep — two moth rows, a scripted-LLM row (its memory built on first use) and a DQN
row (a few training episodes, trained on first use) — runs through each launcher on one shared
cache folder; every job's ``trials.csv`` and the sweep summary must land in the one sweep
folder. The Ray test starts a real Ray head (``ray start --head``, dashboard off) in another
folder than the sweep's, connects the launcher to it, and stops it (every process of it) in
teardown. A launcher whose plugin is missing is one sentence naming the extra.
"""

from __future__ import annotations

import csv
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterator

import pytest

from oslkit.net import free_port


def cli_env(cache_dir: Path) -> dict[str, str]:
    """The environment of a ``python -m oslkit`` child (as tests/conftest.py's ``cli_env``)."""
    return {**os.environ, "PYTHONIOENCODING": "utf-8", "OSLKIT_CACHE_DIR": str(cache_dir),
            "NO_COLOR": "1", "PYTHONUNBUFFERED": "1", "LITELLM_LOCAL_MODEL_COST_MAP": "True"}


TINY_DQN = ["task.n_envs=4", "task.batch_size=16", "task.buffer_size=1000",
            "task.learning_starts=32", "task.gradient_steps=1", "task.device=cpu",
            "task.curve_every=2", "episode.time_limit_s=40"]

#: the sweep's rows that need more than a group option: experiments of the test's own, in a
#: config folder passed with --config-dir (as a user's would be)
EXPERIMENTS = {
    "launch_llm": """# @package _global_
# the LLM pipeline with the scripted backend and a hashing-embedder memory (builds in seconds)
defaults:
  - override /policy: llm
  - override /encoder: scenario
  - override /retriever: qdrant
  - override /llm_backend: scripted
experiment: launch_llm
plume_source:
  flip: true
llm_backend:
  mode: threshold
episode:
  decision_period_steps: 5
retriever:
  k: 3
  embedder: hashing
  path: ${cache_dir}/memory/launchers_hashing
  build_if_missing: true
  read_only: true
""",
    "launch_dqn": """# @package _global_
defaults:
  - dqn_original
  - _self_
experiment: launch_dqn
policy:
  episodes: 4
  train_overrides: [%s]
""" % ", ".join(TINY_DQN),
}
ROWS = ["original_moth", "flipped_moth", "launch_llm", "launch_dqn"]
TRIALS = 3


def _skip_without(module: str) -> None:
    try:
        __import__(module)
    except ImportError:
        pytest.skip(f"{module} is not installed: pip install 'oslkit[cluster]'")


@pytest.fixture(scope="module")
def sweep_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One cache for every launcher's sweep: the first builds the frames, the memory and the
    DQN snapshot (inside its own parallel jobs), the others reuse them."""
    return tmp_path_factory.mktemp("launchers-cache")


@pytest.fixture(scope="module")
def config_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("launchers-conf")
    (root / "experiment").mkdir()
    for name, text in EXPERIMENTS.items():
        (root / "experiment" / f"{name}.yaml").write_text(text, encoding="utf-8")
    return root


def run_sweep(tmp_path: Path, cache: Path, config_dir: Path, *launcher: str,
              timeout: float = 900, env: dict[str, str] | None = None) -> tuple[int, str, Path]:
    """The test sweep through ``launcher`` overrides, from ``tmp_path``, with ``env`` added to
    its environment; (status, output, the sweep folder)."""
    argv = [sys.executable, "-m", "oslkit", "--multirun", "--config-dir", str(config_dir),
            *launcher, f"+experiment={','.join(ROWS)}", f"episode.trials={TRIALS}",
            f"cache_dir={cache}", "output.progress=false", "output.plot=false"]
    proc = subprocess.run(argv, cwd=tmp_path, env={**cli_env(cache), **(env or {})},
                          capture_output=True, text=True, encoding="utf-8", timeout=timeout)
    out = proc.stdout + proc.stderr
    sweeps = sorted(p for p in (tmp_path / "multirun").glob("*") if p.is_dir()) \
        if (tmp_path / "multirun").is_dir() else []
    return proc.returncode, out, sweeps[-1] if sweeps else tmp_path / "multirun"


def check_sweep_folder(status: int, out: str, sweep: Path) -> None:
    assert status == 0, out[-4000:]
    assert "Traceback" not in out, out[-4000:]
    with open(sweep / "sweep_summary.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["experiment"] for r in rows) == sorted(ROWS), rows
    assert all(int(r["trials"]) == TRIALS for r in rows)
    for r in rows:
        with open(sweep / r["job"] / "trials.csv", newline="", encoding="utf-8") as fh:
            assert len(list(csv.DictReader(fh))) == TRIALS, r["job"]
        assert (sweep / r["job"] / "summary.csv").is_file()
    assert (sweep / "sweep_summary.md").is_file() and (sweep / "multirun.yaml").is_file()


# ----------------------------------------------------------------------------- missing plugins
def _hide_launchers(tmp_path: Path) -> dict[str, str]:
    """A CLI environment in which the launcher plugins cannot be imported (as if the extra
    were not installed): a sitecustomize marks their modules missing."""
    shim = tmp_path / "shim"
    shim.mkdir()
    (shim / "sitecustomize.py").write_text("import sys\n" + "".join(
        f"sys.modules['hydra_plugins.{m}'] = None\n" for m in (
            "hydra_joblib_launcher", "hydra_ray_launcher", "hydra_submitit_launcher")))
    env = cli_env(tmp_path / "cache")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(shim), env.get("PYTHONPATH")]))
    return env


@pytest.mark.parametrize("launcher, plugin", [
    ("joblib", "hydra-joblib-launcher"),        # no config of ours: Hydra finds none
    ("ray", "hydra-ray-launcher"),              # ours composes; its target cannot be imported
    ("submitit_slurm", "hydra-submitit-launcher"),
])
def test_a_missing_launcher_plugin_is_one_sentence_naming_the_extra(tmp_path, launcher, plugin):
    proc = subprocess.run([sys.executable, "-m", "oslkit", "--multirun",
                           f"hydra/launcher={launcher}", "+experiment=original_moth,flipped_moth",
                           "episode.trials=2"], cwd=tmp_path, env=_hide_launchers(tmp_path),
                          capture_output=True, text=True, encoding="utf-8", timeout=300)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip() == (
        f"oslkit: error: hydra/launcher={launcher} needs Hydra's launcher plugin {plugin}, "
        f"which is not installed: pip install 'oslkit[cluster]'"), proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    assert not (tmp_path / "multirun").exists()


def test_our_launcher_configs_take_their_defaults_from_conf():
    from oslkit.app import _compose, _load
    from oslkit.searchpath import with_search_path

    _, _, dirs = _load()
    ray = _compose(with_search_path(["hydra/launcher=ray"], dirs), hydra_config=True)
    assert ray.hydra.launcher.ray.init.include_dashboard is False
    assert ray.hydra.launcher.ray.init.address == "local"
    assert ray.hydra.launcher.ray.init.object_store_memory is None
    slurm = _compose(with_search_path(["hydra/launcher=submitit_slurm"], dirs), hydra_config=True)
    assert slurm.hydra.launcher.timeout_min == 720 and slurm.hydra.launcher.cpus_per_task == 2


# ----------------------------------------------------------------------------- joblib, submitit
@pytest.mark.slow  # real sweeps through each launcher: 20-50 s each
def test_a_sweep_through_joblib_lands_in_one_folder(tmp_path, sweep_cache, config_dir):
    _skip_without("hydra_plugins.hydra_joblib_launcher")
    status, out, sweep = run_sweep(tmp_path, sweep_cache, config_dir, "hydra/launcher=joblib",
                                   "hydra.launcher.n_jobs=2")
    check_sweep_folder(status, out, sweep)
    assert "Joblib.Parallel(n_jobs=2" in out


@pytest.mark.slow  # real sweeps through each launcher: 20-50 s each
def test_a_sweep_through_submitit_local_lands_in_one_folder(tmp_path, sweep_cache, config_dir):
    _skip_without("hydra_plugins.hydra_submitit_launcher")
    status, out, sweep = run_sweep(tmp_path, sweep_cache, config_dir,
                                   "hydra/launcher=submitit_local")
    check_sweep_folder(status, out, sweep)
    logs = list((sweep / ".submitit").glob("*/*_log.out"))
    assert len(logs) == len(ROWS)  # one submitit job per row, each with its own log


# ----------------------------------------------------------------------------- Ray
def _session_pids(sid: int) -> list[int]:
    """Processes (not zombies) of the session ``sid``."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":  # fields: state, ppid, pgrp, session
            pids.append(int(entry.name))
    return pids


@pytest.fixture
def ray_head() -> Iterator[tuple[str, Path, dict[str, str]]]:
    """A Ray head on this machine (``ray start --head --block``, dashboard off) started from a
    folder of its own, in a session of its own so that teardown stops exactly its processes."""
    _skip_without("ray")
    ray = Path(sys.executable).with_name("ray")
    if not ray.exists():
        pytest.skip("the `ray` command is not installed: pip install 'oslkit[cluster]'")
    # a short temporary folder: Ray's unix sockets live under it (at most 107 characters)
    temp = Path(tempfile.mkdtemp(prefix="oslray-", dir="/tmp"))
    port = free_port()
    # Ray ≥ 2.59 starts a local cluster with token authentication and refuses to start a head
    # without a token (none is in ~/.ray on a fresh machine): the cluster gets a token of its
    # own, which the sweep (the client) is given too; nothing is written to ~/.ray
    auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", PYTHONIOENCODING="utf-8",
               LITELLM_LOCAL_MODEL_COST_MAP="True", **auth)
    log = open(temp / "ray-start.log", "w")
    proc = subprocess.Popen(
        [str(ray), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
         "--include-dashboard=false", "--num-cpus=2", "--disable-usage-stats",
         f"--temp-dir={temp}",
         # free ports for what Ray would otherwise put on fixed ones (10001, 8265, 52365, …),
         # so that another Ray on this machine does not collide with the test's
         *(f"--{flag}={free_port()}" for flag in (
             "dashboard-port", "ray-client-server-port", "dashboard-agent-listen-port",
             "dashboard-agent-grpc-port", "metrics-export-port", "runtime-env-agent-port"))],
        cwd=temp, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while "Ray runtime started" not in (temp / "ray-start.log").read_text():
            assert proc.poll() is None, (temp / "ray-start.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "the Ray head did not start in 120 s"
            time.sleep(0.5)
        yield f"127.0.0.1:{port}", temp, auth
    finally:
        # what `ray stop` does, for this cluster only: SIGTERM, then SIGKILL what is left
        for sig, wait_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 10.0)):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            deadline = time.monotonic() + wait_s
            while _session_pids(proc.pid) and time.monotonic() < deadline:
                time.sleep(0.2)
            if not _session_pids(proc.pid):
                break
        proc.wait(timeout=30)
        log.close()
        left = _session_pids(proc.pid)
        assert not left, f"Ray processes left running: {left}"
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow  # real sweeps through each launcher: 20-50 s each
def test_a_sweep_through_a_ray_cluster_lands_in_one_folder(tmp_path, sweep_cache, config_dir,
                                                           ray_head):
    _skip_without("hydra_plugins.hydra_ray_launcher")
    address, head_folder, auth = ray_head
    status, out, sweep = run_sweep(tmp_path, sweep_cache, config_dir, "hydra/launcher=ray",
                                   f"hydra.launcher.ray.init.address={address}", env=auth)
    assert "(_run_job pid=" in out, out[-3000:]  # the jobs ran in the cluster's workers
    check_sweep_folder(status, out, sweep)
    # the workers start in the head's folder: the jobs' (absolute) sweep folder is not there
    assert not (head_folder / "multirun").exists()
