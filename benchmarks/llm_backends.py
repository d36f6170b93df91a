"""The offline LLM routes on the same real 3-shot prompts, in one run: seconds per decision.

The prompts are the first 30 decisions of a recorded ``python -m oslkit +experiment=flipped_3shot``
run (``benchmarks/data/flipped_3shot_prompts.jsonl``: the chat of each decision, exactly as
``decisions.jsonl`` records it; about 630 prompt tokens each). ``--prompts decisions.jsonl``
reads another run's. Every route answers the same prompts at batch 1, 5 and 10 (a batch is
one ``backend.complete`` call, which is what the LLM policy makes per step), in interleaved
order (route after route per batch size and round), so load on the machine hits all alike;
each figure is the median over ``--rounds``:

==================  ===========================================================================
route               what
==================  ===========================================================================
``server``          ``smollm2_server`` (the offline default before issue 12): llama-cpp-python's
                    server (Q4_1 GGUF, built with GGML_NATIVE=OFF as the README says),
                    grammar-constrained, through litellm, one request at a time
``torch f32 plain`` ``smollm2`` in float32 and one token per pass (``draft_tokens=0``): the
                    torch route as first written, with its system-message cache
``torch f32``       ``smollm2`` in float32 with drafted decoding: what a CPU without native
                    bfloat16 (AVX2) runs by default
``smollm2``         ``smollm2`` as configured by default (``dtype=auto``: bfloat16 where the CPU
                    has it natively, drafted decoding)
==================  ===========================================================================

It prints seconds per decision, the speed-up over ``server``, readable replies (decoded in the
paper's ``#### <id>`` format), how many decisions agree with ``smollm2``'s (over every round),
load time and peak memory per route, and the main job's projected time
(``+experiment=flipped_3shot`` on a fresh cache, at decision period 2, the default, and 1):

* the LLM calls: a linear fit of seconds per call against robots per call, summed over the
  robots deciding at each decision step of recorded runs (:data:`PROFILES`);
* the model's load as measured here (the torch routes: the one-time GGUF conversion included);
* everything else the job does, measured by running it (``--skip-job`` leaves it out): the same
  experiment on a fresh cache with an instant scripted LLM (``llm_backend=scripted``) takes the
  start-up, the wind-tunnel frames, the memory build (a child process: moth episodes embedded
  with all-MiniLM-L6-v2), the embedder's load, each decision's embedding and retrieval, the
  steps between decisions and the outputs. Its trials' time per decision is scaled to the
  profile's decisions, as its robots (moth-like) decide a different number of times.

The projection issue 12 printed left that last part out but for a fixed 27 s (a memory build of
21 s and 6 s of start-up measured once on another day) and so came out low (166 s for a job that
took 219 s); without the job run it is printed as what it is, a lower bound.

Usage::

    python benchmarks/llm_backends.py                               # every route, batch 1,5,10
    python benchmarks/llm_backends.py --routes smollm2 --batches 10 --rounds 3
    python benchmarks/llm_backends.py --routes smollm2 --rounds 1 --skip-job   # no job run
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

HERE = Path(__file__).parent
PROMPTS = HERE / "data" / "flipped_3shot_prompts.jsonl"
ROUTES = ("server", "torch f32 plain", "torch f32", "smollm2")
#: robots deciding at each decision step of recorded flipped_3shot runs with smollm2 (issue 12):
#: at period 2 (the default; 60 steps, 256 decisions) and at period 1 (108 steps, 524)
PROFILES = {
    2: [10] * 5 + [9, 8, 8, 8, 8, 7, 6] + [5] * 20 + [4] * 3 + [3] * 3 + [2] * 9 + [1] * 13,
    1: ([10] * 9 + [9] * 2 + [8] * 8 + [7] * 2 + [6] * 2 + [5] * 34 + [4] * 26 + [3] * 9
        + [2] * 9 + [1] * 7),
}
#: the main job, as the projection's job run starts it (with an instant scripted LLM)
MAIN_JOB = ["+experiment=flipped_3shot", "llm_backend=scripted", "llm_backend.mode=threshold"]


@dataclass(frozen=True)
class JobRun:
    """What the main job costs besides its LLM calls, from one run with an instant LLM."""

    wall_s: float
    #: the first-use memory build (the retriever's child process), from the run's log
    build_s: float
    #: from the first trial's start to the results: the steps, embedding and retrieval
    trials_s: float
    decisions: int

    @property
    def per_decision_s(self) -> float:
        """The trials' time per decision (the steps between decisions included)."""
        return self.trials_s / max(self.decisions, 1)

    def rest_s(self, decisions: int) -> float:
        """Everything but the LLM calls and the model's load, for a run of ``decisions``."""
        return self.wall_s - self.trials_s + self.per_decision_s * decisions


def _log_time(text: str, marker: str) -> datetime:
    """The timestamp of the first line of a Hydra job log that contains ``marker``."""
    for line in text.splitlines():
        if marker in line:
            return datetime.strptime(line[1:24], "%Y-%m-%d %H:%M:%S,%f")
    raise ValueError(f"no line with {marker!r} in the job's log")


def measure_job(period: int, workdir: Path) -> JobRun:
    """Run the main job on a fresh cache in ``workdir`` with an instant scripted LLM deciding
    every ``period`` steps, and read its costs from the wall clock, its log and trials.csv."""
    cache, run_dir = workdir / "cache", workdir / "run"
    argv = [sys.executable, "-m", "oslkit", *MAIN_JOB, f"episode.decision_period_steps={period}",
            f"cache_dir={cache}", f"hydra.run.dir={run_dir}", "output.progress=false"]
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, cwd=workdir)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"the job run failed (exit {done.returncode}): "
                         f"{(done.stderr or done.stdout).strip()[-800:]}")
    text = (run_dir / "oslkit.log").read_text(encoding="utf-8")
    built = re.search(r"built the memory \S+ in (\d+) s", text)
    trials_s = (_log_time(text, "oslkit.evaluate][INFO] - results")
                - _log_time(text, "oslkit.evaluate][INFO] - experiment ")).total_seconds()
    with open(run_dir / "trials.csv", newline="", encoding="utf-8") as fh:
        decisions = sum(int(r["decisions"]) for r in csv.DictReader(fh))
    return JobRun(wall_s=wall, build_s=float(built.group(1)) if built else float("nan"),
                  trials_s=trials_s, decisions=decisions)


def load_prompts(path: Path) -> list[list[dict]]:
    rows = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    return [r.get("messages") or r["prompt"] for r in rows]


def vm_hwm_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def build(route: str, tmp: Path):
    from oslkit.interfaces import BuildContext

    ctx = BuildContext(slot="llm_backend", rng=np.random.default_rng(0), cache_dir=tmp)
    if route == "server":
        from oslkit_plugins.llm.local import LocalConfig, LocalLLMBackend

        return LocalLLMBackend(LocalConfig(cache=False, timeout_s=900, max_retries=0), ctx)
    from oslkit_plugins.llm.torch_local import TorchLocalBackend, TorchLocalConfig

    options = {"torch f32 plain": {"dtype": "float32", "draft_tokens": 0},
               "torch f32": {"dtype": "float32"}, "smollm2": {}}[route]
    return TorchLocalBackend(TorchLocalConfig(cache=False, **options), ctx)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--routes", default=",".join(ROUTES))
    ap.add_argument("--batches", default="1,5,10")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--prompts", type=Path, default=PROMPTS)
    ap.add_argument("--max-tokens", type=int, default=160, help="the LLM policy's default")
    ap.add_argument("--skip-job", action="store_true",
                    help="do not run the main job with an instant LLM: the projection is then "
                         "a lower bound (the LLM calls and the model's load only)")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)

    from oslkit.types import ChatRequest
    from oslkit_plugins.llm.decoder import decode_action

    routes = [r.strip() for r in args.routes.split(",") if r.strip()]
    unknown = sorted(set(routes) - set(ROUTES))
    if unknown:
        ap.error(f"unknown routes {unknown}; choose from {', '.join(ROUTES)}")
    batches = [int(b) for b in args.batches.split(",")]
    chats = load_prompts(args.prompts)
    requests = [ChatRequest(c, {"temperature": 0.0, "max_tokens": args.max_tokens}) for c in chats]
    sets = {}
    start = 0
    for b in batches:  # batch b gets its own prompts, the same for every route
        if start + b > len(requests) - 1:
            start = 0
        sets[b] = requests[start:start + b]
        start += b
    print(f"# offline LLM routes: SmolLM2-135M-Instruct; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, python {platform.python_version()}; {len(chats)} real 3-shot "
          f"prompts from {args.prompts.name}; max_tokens {args.max_tokens}, temperature 0, cache off, "
          f"median of {args.rounds} rounds")
    print(f"# load average before: {os.getloadavg()[0]:.2f}", flush=True)

    walls: dict = {}
    stats: dict = {}
    actions: dict = {}
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        backends, info = {}, {}
        for route in routes:  # load everything first, then measure interleaved
            t0 = time.perf_counter()
            be = build(route, tmp)  # torch: the first one converts the GGUF into tmp/models
            load_s = time.perf_counter() - t0
            be.complete(requests[-1:])  # warm-up, on a prompt no batch uses (llama.cpp's server
            # would otherwise find the first measured prompt whole in its slot cache)
            backends[route] = be
            info[route] = {"load_s": load_s, "converted": getattr(be, "converted", None),
                           "dtype": getattr(be, "dtype", "Q4_1 (llama.cpp)")}
            print(f"# {route}: loaded in {load_s:.1f} s"
                  f"{' (incl. the one-time GGUF conversion)' if getattr(be, 'converted', False) else ''}",
                  flush=True)
        try:
            for _ in range(args.rounds):
                for b in batches:
                    for route in routes:
                        t0 = time.perf_counter()
                        out = backends[route].complete(sets[b])
                        wall = time.perf_counter() - t0
                        walls.setdefault((route, b), []).append(wall)
                        s = stats.setdefault((route, b), {"n": 0, "paper": 0, "errors": 0, "prompt": 0, "gen": 0})
                        s["n"] += len(out)
                        s["errors"] += sum(c.error is not None for c in out)
                        s["paper"] += sum(decode_action(c.text).method == "paper" for c in out)
                        s["prompt"] += sum(c.prompt_tokens for c in out)
                        s["gen"] += sum(c.completion_tokens for c in out)
                        # every round's, not the last one's: the agreement column counts them all
                        actions.setdefault((route, b), []).extend(
                            decode_action(c.text).action for c in out)
                        print(f"  {route:<15} batch {b:>2}: {wall / len(out):6.2f} s/decision", flush=True)
        finally:
            for route, be in backends.items():
                if route == "server" and getattr(be, "servers", None):
                    info[route]["peak_mb"] = vm_hwm_mb(be.servers[0].proc.pid)
                be.close()
    self_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for route in routes:
        info[route].setdefault("peak_mb", self_peak)
    print(f"# load average after: {os.getloadavg()[0]:.2f}")
    print()

    def per_decision(route: str, b: int) -> float:
        return float(np.median(walls[(route, b)])) / b

    head = (f"{'route':<15} {'batch':>5} {'s/decision':>10} {'vs server':>9} {'readable':>9} "
            f"{'errors':>6} {'same as smollm2':>15} {'prompt tok':>10} {'reply tok':>9}")
    print(head)
    print("-" * len(head))
    for b in batches:
        for route in routes:
            s = stats[(route, b)]
            per = per_decision(route, b)
            ratio = f"{per_decision('server', b) / per:.1f}×" if "server" in routes else "-"
            same = "-"
            if "smollm2" in routes:
                mine, ref = actions[(route, b)], actions[("smollm2", b)]
                same = f"{sum(a == r for a, r in zip(mine, ref))}/{len(ref)}"
            print(f"{route:<15} {b:>5} {per:>10.2f} {ratio:>9} {s['paper']:>4}/{s['n']:<4} {s['errors']:>6} "
                  f"{same:>15} {s['prompt'] / s['n']:>10.0f} {s['gen'] / s['n']:>9.1f}")
    print()
    print("load s: first build (torch: includes the one-time conversion when 'converted'); peak MB: "
          "the llama.cpp server process's VmHWM, or this benchmark process's max RSS (all torch "
          "routes together, conversion included)")
    for route in routes:
        i = info[route]
        print(f"  {route:<15} {i['dtype']:<17} load {i['load_s']:5.1f} s{' (converted)' if i['converted'] else '':<12} "
              f"peak {i['peak_mb']:.0f} MB")
    if len(batches) >= 2:
        job = None
        if not args.skip_job:
            print(f"\n# running the main job with an instant LLM for the projection "
                  f"({' '.join(MAIN_JOB)}, period 2, fresh cache) …", flush=True)
            with tempfile.TemporaryDirectory() as workdir:
                job = measure_job(2, Path(workdir))
        print_projection(routes, batches, walls, info, job)
    return 0


def print_projection(routes: list[str], batches: list[int], walls: dict, info: dict,
                     job: JobRun | None) -> None:
    """The main job's projected time per route and decision period, with what it is made of."""
    print()
    print("projected main job (+experiment=flipped_3shot on a fresh cache) = the LLM calls (a "
          "linear fit of seconds per call against robots per call, over the robots deciding at "
          "each decision step of a recorded run) + the model's load above (the torch routes "
          "share the first one's, which converts the GGUF)"
          + (" + the rest of the job, measured" if job else ""))
    if job is None:
        print("  LOWER BOUNDS: the rest of the job was not run (--skip-job): the start-up, the "
              "wind-tunnel frames, the memory build (~20-30 s), the embedder's load, each "
              "decision's embedding and retrieval, the steps between decisions and the outputs "
              "are left out")
    else:
        print(f"  the rest: the same job with an instant scripted LLM took {job.wall_s:.0f} s "
              f"(memory build {job.build_s:.0f} s; trials {job.trials_s:.0f} s over "
              f"{job.decisions} decisions, {job.per_decision_s:.3f} s each, scaled to the "
              f"profile's decisions; measured at period 2, applied to period 1 too, where it "
              f"counts the steps between decisions that period 1 does not have)")
    xs = np.array(batches, dtype=float)
    for route in routes:
        ys = np.array([np.median(walls[(route, b)]) for b in batches])
        slope, icpt = np.polyfit(xs, ys, 1)
        # a fresh cache converts the GGUF first: the torch routes share the first one's load
        load = info[route]["load_s"] if route == "server" else max(
            info[r]["load_s"] for r in routes if r != "server")
        cells = []
        for period, profile in PROFILES.items():
            calls = sum(icpt + slope * n for n in profile)
            decisions = sum(profile)
            rest = job.rest_s(decisions) if job else 0.0
            total = calls + load + rest
            parts = f"{calls:.0f} calls + {load:.0f} load" + (f" + {rest:.0f} rest" if job else "")
            cells.append(f"period {period}: {'≥ ' if job is None else ''}{total:5.0f} s "
                         f"({parts}; {calls / decisions:.2f} s/decision over {decisions})")
        print(f"  {route:<15} " + "   ".join(cells))


if __name__ == "__main__":
    sys.exit(main())
