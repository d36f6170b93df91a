"""The offline LLM routes on the same real 3-shot prompts, in one run: seconds per decision.

The prompts are the first 30 decisions of a recorded ``python -m oslkit +experiment=flipped_3shot``
run (``benchmarks/data/flipped_3shot_prompts.jsonl``: the chat of each decision, exactly as
``decisions.jsonl`` records it; about 630 prompt tokens each). ``--prompts decisions.jsonl``
reads another run's. Every route answers the same prompts at batch 1, 5 and 10 (a batch is
one ``backend.complete`` call, which is what the LLM policy makes per step), in interleaved
order (route after route per batch size and round), so load on the machine hits all alike:

=================  ============================================================================
route              what
=================  ============================================================================
``llama_cpp``      the default (``smollm2``): llama-cpp-python's server (Q4_1 GGUF), grammar-constrained,
                   through litellm (one request at a time at the server)
``torch``          in-process torch, float32 weights converted once from the GGUF, the batch in
                   one generation call, answer constrained, **no** shared-prefix cache
``torch+prefix``   the same with the system message's KV cache computed once and reused: what
                   ``llm_backend=smollm2_torch`` runs
``torch free``     the default without the answer constraint (free text, ended by the model)
=================  ============================================================================

It prints seconds per decision (wall time of the calls / decisions), readable replies (decoded
in the paper's ``#### <id>`` format), load time and peak memory per route, the speed-up over
``llama_cpp``, and the main job's projected time from a recorded run's profile of robots per
decision step.

Usage::

    python benchmarks/llm_backends.py                       # every route, batch 1,5,10, 1 round
    python benchmarks/llm_backends.py --routes torch+prefix --batches 10 --rounds 3
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

HERE = Path(__file__).parent
PROMPTS = HERE / "data" / "flipped_3shot_prompts.jsonl"
ROUTES = ("llama_cpp", "torch", "torch+prefix", "torch free")
#: robots deciding at each decision step of a recorded flipped_3shot run at period 5 (25 steps,
#: 105 decisions; the llama.cpp run of issue 12 made 104)
PROFILE_P5 = [10, 10, 9, 8, 7, 5, 5, 5, 5, 5, 5, 4, 4, 3, 3, 3, 3, 3, 2, 1, 1, 1, 1, 1, 1]
MEMORY_BUILD_S = 34.0  # building the memory on a fresh cache (docs/llm.md, this machine)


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
    if route == "llama_cpp":
        from oslkit_plugins.llm.local import LocalConfig, LocalLLMBackend

        return LocalLLMBackend(LocalConfig(cache=False, timeout_s=900, max_retries=0), ctx)
    from oslkit_plugins.llm.torch_local import TorchLocalBackend, TorchLocalConfig

    return TorchLocalBackend(TorchLocalConfig(cache=False, prefix_cache=route != "torch",
                                              constrain=route != "torch free"), ctx)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--routes", default=",".join(ROUTES))
    ap.add_argument("--batches", default="1,5,10")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--prompts", type=Path, default=PROMPTS)
    ap.add_argument("--max-tokens", type=int, default=160, help="the LLM policy's default")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)

    from oslkit.types import ChatRequest
    from oslkit_plugins.llm.decoder import decode_action

    routes = [r.strip() for r in args.routes.split(",") if r.strip()]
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
          f"prompts from {args.prompts.name}; max_tokens {args.max_tokens}, temperature 0, cache off")
    print(f"# load average before: {os.getloadavg()[0]:.2f}", flush=True)

    stats: dict = {}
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
            info[route] = {"load_s": load_s, "converted": getattr(be, "converted", None)}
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
                        s = stats.setdefault((route, b), {"wall": 0.0, "n": 0, "paper": 0, "errors": 0,
                                                          "prompt": 0, "gen": 0})
                        s["wall"] += wall
                        s["n"] += len(out)
                        s["errors"] += sum(c.error is not None for c in out)
                        s["paper"] += sum(decode_action(c.text).method == "paper" for c in out)
                        s["prompt"] += sum(c.prompt_tokens for c in out)
                        s["gen"] += sum(c.completion_tokens for c in out)
                        print(f"  {route:<13} batch {b:>2}: {wall / len(out):6.2f} s/decision", flush=True)
        finally:
            for route, be in backends.items():
                if route == "llama_cpp" and getattr(be, "servers", None):
                    info[route]["peak_mb"] = vm_hwm_mb(be.servers[0].proc.pid)
                be.close()
    self_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for route in routes:
        info[route].setdefault("peak_mb", self_peak)
    print(f"# load average after: {os.getloadavg()[0]:.2f}")
    print()
    head = (f"{'route':<13} {'batch':>5} {'s/decision':>10} {'vs llama_cpp':>12} {'readable':>9} "
            f"{'errors':>6} {'prompt tok':>10} {'reply tok':>9}")
    print(head)
    print("-" * len(head))
    for b in batches:
        base = stats.get(("llama_cpp", b))
        for route in routes:
            s = stats[(route, b)]
            per = s["wall"] / s["n"]
            ratio = f"{base['wall'] / base['n'] / per:.1f}×" if base else "-"
            print(f"{route:<13} {b:>5} {per:>10.2f} {ratio:>12} {s['paper']:>4}/{s['n']:<4} {s['errors']:>6} "
                  f"{s['prompt'] / s['n']:>10.0f} {s['gen'] / s['n']:>9.1f}")
    print()
    print("load s: first build (torch: includes the one-time conversion when 'converted'); peak MB: "
          "the llama.cpp server process's VmHWM, or this benchmark process's max RSS (all torch "
          "routes together, conversion included)")
    for route in routes:
        i = info[route]
        print(f"  {route:<13} load {i['load_s']:.1f} s{' (converted)' if i['converted'] else ''}, "
              f"peak {i['peak_mb']:.0f} MB")
    # projection: a linear fit of seconds per call against batch size, over the recorded profile
    if len(batches) >= 2:
        print()
        print(f"projected main job (+experiment=flipped_3shot, {sum(PROFILE_P5)} decisions in "
              f"{len(PROFILE_P5)} steps at period 5; period 1 ≈ 5× the steps; + {MEMORY_BUILD_S:.0f} s "
              f"memory build on a fresh cache, + load):")
        for route in routes:
            xs = np.array(batches, dtype=float)
            ys = np.array([stats[(route, b)]["wall"] / args.rounds for b in batches])
            slope, icpt = np.polyfit(xs, ys, 1)
            calls = sum(icpt + slope * n for n in PROFILE_P5)
            fixed = MEMORY_BUILD_S + info[route]["load_s"]
            print(f"  {route:<13} period 5: {calls + fixed:6.0f} s   period 1: {5 * calls + fixed:6.0f} s  "
                  f"(per call ≈ {icpt:.2f} s + {slope:.2f} s × robots)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
