"""Loop throughput: agent-steps per second of the full episode loop, on one core.

Runs the real pipeline (windtunnel PIV plume, chemical + anemometer sensors, moth policy,
kinematic actuator, the installed plugin manager's hooks) through ``Session.run_trials`` →
``oslkit.loop.run_batch``, twice:

* batch 1024: all episodes advance in lockstep (one ``run_batch`` call);
* batch 1: the same 1024 episodes one after another (``episode.batch_size=1``, a Python loop
  of 1024 ``run_batch`` calls): the hardware case, and the per-step overhead of the framework.

An agent-step is one (robot, step) pair actually simulated: the sum of ``TrialResult.steps``.
Frame generation and loading happen in a warm-up run that is not timed. Only the loop is timed:
the ``evaluate`` task's file recorder and progress bar are not registered (they are I/O, not loop).

The default start region, downstream on the −y side of the tunnel (x 150…195, y −100…−60 cm),
makes episodes last: the paper's moth rule casts towards +y, so every robot crosses the tunnel
and most find the plume on the way (about 113 steps per episode, the longest 152), where the
experiment's own region (x 100…190, y −80…80) gives about 58. The time limit (400 s) is never
reached by the fixed-side moth rule; it matters for ``--policy moth_alternate``.

Each figure is the best of several repeats (median and worst are printed too). Wall-clock
rates are the headline; the CPU-time rate (this process's CPU seconds) is printed beside them
because a shared core makes wall time noisy: where the two differ, the machine was busy.

Usage::

    python benchmarks/loop_throughput.py                    # defaults: see --help
    python benchmarks/loop_throughput.py --records on --batches 1024
    python benchmarks/loop_throughput.py --policy moth_alternate --x-range 100 190 --y-range -80 80
"""

from __future__ import annotations

import os

# One core, one thread: set before numpy is imported (BLAS pools are sized at import time).
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
             "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402


@dataclass
class Measurement:
    batch: int
    records: bool
    episodes: int
    agent_steps: int
    lockstep_steps: int
    times_s: list[float]  # wall clock
    cpu_s: list[float]  # this process's CPU time: unaffected by waiting for a shared core

    @property
    def best_rate(self) -> float:
        return self.agent_steps / min(self.times_s)

    @property
    def median_rate(self) -> float:
        return self.agent_steps / statistics.median(self.times_s)

    @property
    def worst_rate(self) -> float:
        return self.agent_steps / max(self.times_s)

    @property
    def best_cpu_rate(self) -> float:
        return self.agent_steps / min(self.cpu_s)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--episodes", type=int, default=1024,
                   help="episodes per measurement, run in batches of each --batches size")
    p.add_argument("--experiment", default="original_moth",
                   help="experiment config to run (original_moth, flipped_moth)")
    p.add_argument("--policy", default="moth", help="policy option (moth, moth_alternate)")
    p.add_argument("--time-limit-s", type=float, default=400.0,
                   help="episode time limit (s; one step per second)")
    p.add_argument("--x-range", type=float, nargs=2, default=(150.0, 195.0),
                   help="start x range (map units, cm)")
    p.add_argument("--y-range", type=float, nargs=2, default=(-100.0, -60.0),
                   help="start y range (map units, cm)")
    p.add_argument("--records", choices=("on", "off", "both"), default="both",
                   help="per-step columns (output.records): on is the default of a run")
    p.add_argument("--batches", type=int, nargs="+", default=(1024, 1),
                   help="batch sizes to measure (the ratio is first / last)")
    p.add_argument("--repeats", type=int, default=7,
                   help="timed repeats per measurement of a batch > 1")
    p.add_argument("--single-repeats", type=int, default=3,
                   help="timed repeats per measurement at batch 1 (each takes seconds)")
    p.add_argument("--cpu", type=int, default=None,
                   help="pin to this CPU (default: the least busy one; -1: do not pin)")
    p.add_argument("--cache-dir", default=None,
                   help="plume frame cache (default: a temporary folder, removed at exit)")
    p.add_argument("--profile", action="store_true",
                   help="also print a cProfile of one run at the first batch size")
    return p.parse_args(argv)


def _busy_jiffies() -> dict[int, int]:
    """Busy time (all but idle and iowait) of each CPU so far, from Linux's /proc/stat."""
    busy = {}
    with open("/proc/stat") as fh:
        for line in fh:
            name, *fields = line.split()
            if name.startswith("cpu") and name[3:].isdigit():
                values = [int(v) for v in fields]
                busy[int(name[3:])] = sum(values) - values[3] - values[4]
    return busy


def least_busy_cpu(allowed: set[int], sample_s: float = 0.5) -> int:
    """The allowed CPU that was least busy over a short sample (on a shared machine, the one
    other work is not using); the lowest-numbered one where /proc/stat cannot be read."""
    try:
        before = _busy_jiffies()
        time.sleep(sample_s)
        after = _busy_jiffies()
        return min(sorted(allowed), key=lambda c: after.get(c, 0) - before.get(c, 0))
    except (OSError, ValueError, IndexError):
        return min(allowed)


def pin(cpu: int | None) -> str:
    if cpu == -1 or not hasattr(os, "sched_setaffinity"):
        return "not pinned"
    cpu = least_busy_cpu(os.sched_getaffinity(0)) if cpu is None else cpu
    os.sched_setaffinity(0, {cpu})
    return f"pinned to CPU {cpu}"


def make_session(args: argparse.Namespace, cache_dir: str, batch: int, records: bool) -> Any:
    """A Session of the benchmark's config (oslkit is imported here, after the thread settings)."""
    from oslkit import Session, compose

    cfg = compose([
        f"+experiment={args.experiment}", f"policy={args.policy}", f"cache_dir={cache_dir}",
        f"episode.trials={args.episodes}", f"episode.batch_size={batch}",
        f"episode.time_limit_s={args.time_limit_s}",
        f"episode.start.x_range=[{args.x_range[0]},{args.x_range[1]}]",
        f"episode.start.y_range=[{args.y_range[0]},{args.y_range[1]}]",
        f"output.records={str(records).lower()}",
    ])
    return Session(cfg)


def measure(args: argparse.Namespace, cache_dir: str, batch: int, records: bool) -> Measurement:
    print(f"measuring batch {batch}, records {'on' if records else 'off'} …", file=sys.stderr,
          flush=True)
    with make_session(args, cache_dir, batch, records) as session:
        results = session.run_trials()  # warm-up: loads (or generates) and caches the frames
        steps = [r.steps for r in results]
        times, cpu = [], []
        for _ in range(args.repeats if batch > 1 else args.single_repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            again = session.run_trials()
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            if [r.steps for r in again] != steps:
                raise RuntimeError("the loop is not deterministic: step counts differ between runs")
    return Measurement(min(batch, len(results)), records, len(results), sum(steps), max(steps),
                       times, cpu)


def profile(args: argparse.Namespace, cache_dir: str, batch: int, records: bool) -> None:
    import cProfile
    import pstats

    with make_session(args, cache_dir, batch, records) as session:
        session.run_trials()
        prof = cProfile.Profile()
        prof.enable()
        session.run_trials()
        prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(25)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    pinned = pin(args.cpu)
    records_modes = {"on": [True], "off": [False], "both": [True, False]}[args.records]
    with tempfile.TemporaryDirectory(prefix="oslkit-bench-") as tmp:
        cache_dir = args.cache_dir or tmp
        rows = [measure(args, cache_dir, b, r) for r in records_modes for b in args.batches]
        if args.profile:
            profile(args, cache_dir, args.batches[0], records_modes[0])

    mean_steps = rows[0].agent_steps / rows[0].episodes
    print(f"# loop throughput: {args.experiment}, policy={args.policy}, {args.episodes} episodes, "
          f"time limit {args.time_limit_s:g} s, start x {args.x_range[0]:g}…{args.x_range[1]:g}, "
          f"y {args.y_range[0]:g}…{args.y_range[1]:g}; {mean_steps:.0f} steps per episode on "
          f"average, the longest {rows[0].lockstep_steps}")
    print(f"# Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{os.cpu_count()} CPUs, {pinned}, 1 BLAS/OpenMP thread; best, median and worst of "
          f"{args.repeats} repeats ({args.single_repeats} at batch 1)")
    head = (f"{'batch':>6} {'records':>7} {'agent-steps':>11} {'longest':>7} {'best s':>8} "
            f"{'best steps/s':>13} {'median steps/s':>14} {'worst steps/s':>13} "
            f"{'best CPU steps/s':>16}")
    print(head)
    print("-" * len(head))
    for m in rows:
        print(f"{m.batch:>6} {'on' if m.records else 'off':>7} {m.agent_steps:>11,} "
              f"{m.lockstep_steps:>7} {min(m.times_s):>8.3f} {m.best_rate:>13,.0f} "
              f"{m.median_rate:>14,.0f} {m.worst_rate:>13,.0f} {m.best_cpu_rate:>16,.0f}")
    if len(args.batches) > 1:
        for r in records_modes:
            sel = [m for m in rows if m.records == r]
            print(f"ratio batch {sel[0].batch} / batch {sel[-1].batch}, records "
                  f"{'on' if r else 'off'}: {sel[0].best_rate / sel[-1].best_rate:,.0f}x "
                  f"(CPU time: {sel[0].best_cpu_rate / sel[-1].best_cpu_rate:,.0f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
