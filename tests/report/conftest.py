"""Real run folders for the report tests, made once per test session by the real command line:

* a Hydra multirun of the seed paper's rows ``t4_moth`` and ``t5_moth`` (the moth on the
  original and the flipped map: jobs 0 and 1, with ``sweep_summary.csv``,
  ``.hydra/overrides.yaml``, ``steps.csv``, ``trajectories.png``), and
* an LLM run of row ``t5_llm`` (``flipped_3shot`` with the scripted backend, reading a tiny
  memory of 24 experiences written here with the hashing embedder), which writes
  ``decisions.jsonl``: Table 5's "(LLM) Adaptive-Hint (3-shot)" and Table 2's "3-shot, flipped
  map" (a row of ours that shares its job);

``sweep`` copies them into one sweep folder (the LLM run as job 2) for a test to change.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # _reportruns, next to this file

from _reportruns import LLM_TRIALS, MOTH_TRIALS, report_env  # noqa: E402


def _start(args: list[str], cwd: Path, cache_dir: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "oslkit", *args, f"cache_dir={cache_dir}",
                             "output.progress=false"], cwd=cwd, env=report_env(cache_dir),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            encoding="utf-8")


_SCENARIO = ("Frame {f}: the robot is at position ({x}, {y}). The odor concentration at the robot "
             "is {c:.2f}. The wind speed is 0.50 m/s and the wind blows toward {d} degrees. The "
             "plume concentration increases as you approach close to the source.")


def _tiny_memory(path: Path) -> None:
    """A memory the retriever reads as it reads a built one (no builder child process: faster)."""
    from oslkit.types import Experience
    from oslkit_plugins.memory import StoreConfig, open_store

    experiences = []
    for i in range(24):
        c = [6.8, 0.02, 3.1, 0.4, 1.7, 0.0][i % 6] + 0.01 * i
        action = 0 if c > 1.0 else 1
        experiences.append(Experience(
            _SCENARIO.format(f=i, x=40 + 6 * i, y=(-1) ** i * 3 * i, c=c, d=(7 * i) % 360),
            f"The concentration {c:.2f} is {'above' if action == 0 else 'not above'} the "
            f"threshold 1.00. Response to user:#### {action}", action, {"step": i}))
    with open_store(StoreConfig(path=str(path), embedder="hashing")) as store:
        store.add(experiences)


@pytest.fixture(scope="session")
def real_runs(tmp_path_factory: pytest.TempPathFactory, cache_dir: Path) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("report-runs")
    moth, llm = root / "moth", root / "llm"
    # both at once (the plume's frame cache is built once under its lock)
    procs = [_start(["--multirun", "+row=t4_moth,t5_moth",
                     f"episode.trials={MOTH_TRIALS}", f"hydra.sweep.dir={moth}"], root, cache_dir)]
    _tiny_memory(root / "memory")
    procs.append(_start([
        "+row=t5_llm", "llm_backend=scripted", "llm_backend.mode=threshold",
        "retriever.embedder=hashing", "~retriever.embedder_options.threads",
        f"retriever.path={root / 'memory'}", "episode.decision_period_steps=1",
        f"episode.trials={LLM_TRIALS}",
        "episode.time_limit_s=40", f"hydra.run.dir={llm}"], root, cache_dir))
    try:
        outputs = [p.communicate(timeout=300)[0] for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for p, out in zip(procs, outputs):
        assert p.returncode == 0, out
    return {"moth": moth, "llm": llm}


@pytest.fixture
def sweep(real_runs: dict[str, Path], tmp_path: Path) -> Path:
    """A sweep folder of three real jobs: 0 t4_moth (original_moth), 1 t5_moth (flipped_moth),
    2 t5_llm (flipped_3shot)."""
    folder = tmp_path / "sweep"
    shutil.copytree(real_runs["moth"], folder)
    shutil.copytree(real_runs["llm"], folder / "2")
    for stale in ("report.md", "report.html", "report_files"):
        target = folder / stale
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
    return folder
