"""A sweep on 2 local workers (``hydra/launcher=joblib``) against the sequential multirun.

The workload is the issue's: the non-LLM rows of the paper's Tables 4 and 5 — the DQN after
1000, 3000 and 5000 training episodes and the moth baseline, on the original and the flipped
map — 100 trials each, as ``reproduce`` runs them::

    python -m oslkit --multirun +row=t4_dqn_1000,t4_dqn_3000,t4_dqn_5000,t4_moth,\
        t5_dqn_1000,t5_dqn_3000,t5_dqn_5000,t5_moth episode.trials=100

Before anything is timed, one warm-up (the same sweep at 1 trial a row) fills the cache folder
(``--cache-dir``, a fresh temporary one by default): it generates the wind-tunnel frames and
trains the DQN snapshots (several minutes on an empty cache; pass the cache of an earlier
``reproduce`` to skip it), so that both sides then read the same frames and snapshots. Then the
sweep runs ``--repeats`` times each way, alternating (sequential, parallel, sequential, …),
each a separate ``python -m oslkit --multirun …`` whose wall-clock time (interpreter start to
exit: what a user waits for) is measured. The sequential sweep runs its jobs one after another
in its one process (Hydra's basic launcher); the parallel one hands them to ``--workers``
joblib (loky) worker processes, which start, import oslkit and run the jobs two at a time.

Both sweeps' results are checked to be identical (every job's trials.csv), and the script
prints the times, the ratio sequential / parallel (the issue's target: ≥ 1.7 on 2 workers) and
the load average (other processes on the machine slow either side). The measured figures and
why the target is out of reach for these rows are in benchmarks/README.md.

Usage::

    python benchmarks/sweep_parallel.py --cache-dir ~/.cache/oslkit
    python benchmarks/sweep_parallel.py --repeats 3 --workers 2 --trials 100
    python benchmarks/sweep_parallel.py --rows +experiment=original_moth,flipped_moth
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROWS = ["t4_dqn_1000", "t4_dqn_3000", "t4_dqn_5000", "t4_moth",
        "t5_dqn_1000", "t5_dqn_3000", "t5_dqn_5000", "t5_moth"]


def sweep(cache: Path, out: Path, trials: int, launcher: list[str],
          rows: str) -> tuple[float, float]:
    """One multirun of ``rows`` (a ``+group=a,b,…`` sweep) into ``out``: its wall-clock seconds
    and the CPU seconds of its processes (the launching one and its workers)."""
    argv = [sys.executable, "-m", "oslkit", "--multirun", *launcher,
            rows, f"episode.trials={trials}", f"cache_dir={cache}",
            f"hydra.sweep.dir={out}", "output.progress=false", "output.plot=false"]
    env = dict(os.environ, LITELLM_LOCAL_MODEL_COST_MAP="True")
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - t0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"sweep failed ({done.returncode}): {(done.stdout + done.stderr)[-3000:]}")
    return elapsed, (cpu1.ru_utime + cpu1.ru_stime) - (cpu0.ru_utime + cpu0.ru_stime)


def trials_of(sweep_dir: Path) -> dict[str, str]:
    return {p.parent.name: p.read_text() for p in sorted(sweep_dir.glob("*/trials.csv"))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="cache folder (default: a fresh temporary one, warmed up first)")
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--rows", default="+row=" + ",".join(ROWS),
                        help="the sweep, as an override (default: %(default)s)")
    args = parser.parse_args()
    rows = args.rows
    n_jobs = len(rows.split("=", 1)[1].split(","))

    work = Path(tempfile.mkdtemp(prefix="sweep-parallel-"))
    cache = args.cache_dir or work / "cache"
    print(f"sweep: {rows}; {args.trials} trials each; cache {cache}")

    t0 = time.perf_counter()
    sweep(cache, work / "warmup", 1, [], rows)
    print(f"warm-up (frames + DQN snapshots into the cache, not timed): "
          f"{time.perf_counter() - t0:.1f} s")

    ways = {"sequential (basic launcher)": [],
            f"joblib, {args.workers} workers": ["hydra/launcher=joblib",
                                                f"hydra.launcher.n_jobs={args.workers}"]}
    times: dict[str, list[float]] = {name: [] for name in ways}
    cpus: dict[str, list[float]] = {name: [] for name in ways}
    results: dict[str, dict[str, str]] = {}
    load_before = os.getloadavg()
    for r in range(args.repeats):
        for name, launcher in ways.items():
            out = work / f"{'par' if launcher else 'seq'}-{r}"
            wall, cpu = sweep(cache, out, args.trials, launcher, rows)
            times[name].append(wall)
            cpus[name].append(cpu)
            results.setdefault(name, trials_of(out))
            print(f"  {name:30s} repeat {r + 1}: {wall:6.1f} s wall, {cpu:6.1f} s CPU", flush=True)
    load_after = os.getloadavg()

    seq, par = (statistics.median(t) for t in times.values())
    first, second = results.values()
    same = first == second and len(first) == n_jobs
    print()
    print("| sweep | wall-clock (median of %d) | all runs | CPU time (median) |" % args.repeats)
    print("|---|---:|---|---:|")
    for name, ts in times.items():
        print(f"| {name} | {statistics.median(ts):.1f} s | {', '.join(f'{t:.1f}' for t in ts)} "
              f"| {statistics.median(cpus[name]):.1f} s |")
    print()
    print(f"ratio sequential / parallel: {seq / par:.2f}x (target >= 1.7x)")
    print(f"identical trials.csv in every job: {'yes' if same else 'NO'}")
    print(f"CPUs: {os.cpu_count()}; load average before {load_before[0]:.2f}, "
          f"after {load_after[0]:.2f} (1 min)")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
