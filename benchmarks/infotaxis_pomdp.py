"""Infotaxis on the source-tracking POMDP: batched numpy vs one episode at a time.

Runs 2-D POMDP episodes (default L = lambda_over_dx = 1, I = R_dt = 2, OTTO's default) with
infotaxis, twice:

* batched: ``oslkit_plugins.infotaxis.belief.run_episodes`` with ``--episodes`` episodes
  in a working batch of ``--batch`` (a finished episode's slot is refilled with the next
  one, so the batch stays full until the queue empties; all moves x all hits x all episodes
  are scored by matrix products each step); for reference also as separate batches of
  ``--batch`` run to their end (the long tail then runs at small batch);
* baseline: a straightforward one-episode-at-a-time numpy implementation written below
  (OTTO's ``_infotaxis`` structure: a Python loop over the moves, numpy over hits and cells),
  same model tables, same policy (same tie rule), same random numbers (the counter-based
  stream of each episode's key), on the first ``--baseline-episodes`` keys of the batched run.

Printed: episodes per second of both (wall clock and this process's CPU time), the ratio,
mean steps +- standard error of both (and whether they agree within their errors; since both
consume the same random numbers, the per-episode step counts should also be identical, and
the count of identical episodes is printed), and the belief's memory per episode at the
default grid with the largest batch whose beliefs fit in 2 GiB (and the largest whose peak
working memory of one step, measured with tracemalloc, fits).

BLAS and OpenMP are limited to one thread (set before numpy is imported) so both sides use
one core.

Usage::

    python benchmarks/infotaxis_pomdp.py                        # defaults: see --help
    python benchmarks/infotaxis_pomdp.py --episodes 512 --baseline-episodes 32   # quick
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
             "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402

from oslkit_plugins.infotaxis import belief as bel  # noqa: E402
from oslkit_plugins.infotaxis import pomdp  # noqa: E402

import machine  # noqa: E402  (benchmarks/machine.py, beside this script: the machine line)

GIB = 1 << 30


# ---------------------------------------------------------------------------------------------
# the one-episode-at-a-time baseline
# ---------------------------------------------------------------------------------------------
def _entropy_bits(p: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    logs = np.zeros_like(p)
    pos = p > 0
    logs[pos] = np.log2(p[pos])
    return -(p * logs).sum(axis=axes)


def baseline_episode(model: pomdp.POMDPModel, key: np.uint64, max_steps: int) -> tuple[int, bool]:
    """One infotaxis episode, plain numpy: returns ``(steps, found)``."""
    n, N = model.ndim, model.N
    keys = np.array([key], dtype=np.uint64)
    grid = np.indices(model.shape)                       # (n,) + shape, for distances
    cells = tuple(range(1, 1 + n))                       # the cell axes of an (H,) + shape array
    # initialization: first hit from its marginal, prior, source from the prior
    u = pomdp.uniforms(keys, pomdp.STREAM_FIRST_HIT)[0]
    cdf = np.cumsum(model.first_hit)
    h0 = min(int(np.searchsorted(cdf, u * cdf[-1], side="right")), model.h_max)
    p = np.array(model.priors[h0])
    cdf = np.cumsum(p.ravel())
    u = pomdp.uniforms(keys, pomdp.STREAM_SOURCE)[0]
    flat = min(int(np.searchsorted(cdf, u * cdf[-1], side="right")), p.size - 1)
    source = np.array(np.unravel_index(flat, model.shape))
    agent = np.full(n, N // 2)
    for t in range(max_steps):
        # --- infotaxis: expected entropy of each move, mean distance as the tie-break
        cost = np.full(2 * n, np.inf)
        dist = np.full(2 * n, np.inf)
        for a in range(2 * n):
            new = agent.copy()
            new[a // 2] += 2 * (a % 2) - 1
            if new.min() < 0 or new.max() >= N:
                continue
            sl = tuple(slice(N - 1 - c, 2 * N - 1 - c) for c in new)
            evidence = model.likelihood[(slice(None),) + sl]    # (H,) + shape, 0 at new
            q = p * evidence                                   # P(source, not found, h)
            Q = q.sum(axis=cells)
            post = q / np.where(Q > 0, Q, 1.0).reshape((-1,) + (1,) * n)
            cost[a] = float((Q * _entropy_bits(post, cells)).sum())
            man = np.abs(grid - new.reshape((n,) + (1,) * n)).sum(axis=0)
            dist[a] = float((p * man).sum())
        best = cost.min()
        tied = cost <= best + bel.TIE_TOLERANCE
        d = np.where(tied, dist, np.inf)
        a = int(np.flatnonzero(tied & (d <= d.min() + bel.TIE_TOLERANCE))[0])
        # --- environment
        agent[a // 2] += 2 * (a % 2) - 1
        if np.array_equal(agent, source):
            return t + 1, True
        off = tuple(source - agent + N - 1)
        ph = model.likelihood[(slice(None),) + off]
        cdf = np.cumsum(ph)
        u = pomdp.uniforms(keys, pomdp.STREAM_STEP0 + t)[0]
        h = min(int(np.searchsorted(cdf, u * cdf[-1], side="right")), model.h_max)
        # --- Bayes update
        sl = tuple(slice(N - 1 - c, 2 * N - 1 - c) for c in agent)
        p = p * model.likelihood[(h,) + sl]
        p /= p.sum()
    return max_steps, False


# ---------------------------------------------------------------------------------------------
def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def _peak_step_bytes(model: pomdp.POMDPModel, B: int, seed: int) -> int:
    """Peak traced memory of one policy step + Bayes update at batch ``B`` (beliefs excluded)."""
    keys = pomdp.episode_keys(seed, B)
    agents, sources, _, beliefs = pomdp.initial_states(model, keys)
    bel.choose_moves(model, beliefs, agents, "infotaxis")          # warm the table cache
    tracemalloc.start()
    a = bel.choose_moves(model, beliefs, agents, "infotaxis")
    new, hits, found = pomdp.env_step(model, agents, sources, a, keys, 0)
    keep = ~found
    beliefs[keep] = bel.bayes_update(model, beliefs[keep], new[keep], hits[keep])
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ndim", type=int, default=2)
    ap.add_argument("--lambda-over-dx", type=float, default=1.0)
    ap.add_argument("--R-dt", type=float, default=2.0)
    ap.add_argument("--batch", type=int, default=256, help="working batch size")
    ap.add_argument("--episodes", type=int, default=16384, help="episodes, batched")
    ap.add_argument("--baseline-episodes", type=int, default=1024)
    ap.add_argument("--max-steps", type=int, default=10_000)
    ap.add_argument("--grid-size", type=int, default=None, help="odd N (default: automatic)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"machine: {machine.describe()}")  # the load before the run: the other jobs'

    model = pomdp.make_model(args.ndim, args.lambda_over_dx, args.R_dt, args.grid_size)
    print(f"POMDP: ndim={model.ndim} lambda_over_dx={model.lambda_over_dx} R_dt={model.R_dt} "
          f"grid N={model.N} (cells {model.N ** model.ndim}) h_max={model.h_max}; policy "
          f"infotaxis; step cap {args.max_steps}; one BLAS thread")
    rng = np.random.default_rng(args.seed)
    bel.run_episodes(8, model.ndim, model.lambda_over_dx, model.R_dt, "infotaxis", 1,
                     model=model)                                   # warm-up (table cache)

    # batched: one pool of --batch slots, refilled
    keys = pomdp.episode_keys(rng, args.episodes)
    res, wall, cpu = _timed(lambda: bel.run_episodes(
        args.episodes, model.ndim, model.lambda_over_dx, model.R_dt, "infotaxis",
        keys=keys, max_steps=args.max_steps, model=model, batch_size=args.batch))
    steps, found, n_b = res.steps, res.found, res.steps.size
    m_b, s_b = bel.mean_and_sem(steps[found])
    print(f"batched  ({n_b} episodes, working batch {args.batch}, refilled): "
          f"{n_b / wall:9.1f} episodes/s wall, {n_b / cpu:9.1f} per CPU-s; "
          f"mean steps {m_b:.2f} +- {s_b:.2f} (failures {int((~found).sum())}/{n_b})")
    # the same episodes as separate batches run to their end (no refill)
    n_sep = min(n_b, 4 * args.batch)
    w_sep = 0.0
    for i in range(0, n_sep, args.batch):
        chunk = keys[i:i + args.batch]
        r, w, _ = _timed(lambda: bel.run_episodes(
            chunk.size, model.ndim, model.lambda_over_dx, model.R_dt, "infotaxis",
            keys=chunk, max_steps=args.max_steps, model=model))
        assert np.array_equal(r.steps, steps[i:i + chunk.size])   # batch-independent
        w_sep += w
    print(f"batched  (first {n_sep} as separate batches of {args.batch}, no refill): "
          f"{n_sep / w_sep:9.1f} episodes/s wall (same per-episode steps)")

    # baseline on the first keys
    M = min(args.baseline_episodes, n_b)
    (out, w1, c1) = _timed(lambda: [baseline_episode(model, k, args.max_steps) for k in keys[:M]])
    st1 = np.array([o[0] for o in out])
    fd1 = np.array([o[1] for o in out])
    m_1, s_1 = bel.mean_and_sem(st1[fd1])
    print(f"baseline (one at a time, {M} episodes): {M / w1:9.1f} episodes/s wall, "
          f"{M / c1:9.1f} per CPU-s; mean steps {m_1:.2f} +- {s_1:.2f} "
          f"(failures {int((~fd1).sum())}/{M})")
    same = int((st1 == steps[:M]).sum())
    m_sub, s_sub = bel.mean_and_sem(steps[:M][found[:M]])
    agree = abs(m_b - m_1) <= math.hypot(s_b, s_1)
    ratio_sep = (n_sep / w_sep) / (M / w1)
    print(f"identical per-episode steps on the same keys: {same}/{M} "
          f"(batched on those {M}: {m_sub:.2f} +- {s_sub:.2f})")
    z = abs(m_b - m_1) / math.hypot(s_b, s_1)
    print(f"same episodes, same mean: {m_sub == m_1}; all {n_b} batched vs the {M} baseline "
          f"episodes: |diff| = {abs(m_b - m_1):.2f} = {z:.2f} combined SE "
          f"({'within 1 SE' if agree else 'within 2 SE' if z <= 2 else 'NOT within 2 SE'})")
    ratio_w = (n_b / wall) / (M / w1)
    ratio_c = (n_b / cpu) / (M / c1)
    print(f"speed-up batched / baseline: {ratio_w:.1f}x wall, {ratio_c:.1f}x CPU "
          f"(target >= 10x); separate batches without refill: {ratio_sep:.1f}x wall")

    # memory
    per_ep = model.N ** model.ndim * np.dtype(np.float64).itemsize
    peak = _peak_step_bytes(model, args.batch, args.seed + 1)
    work = peak / args.batch
    print(f"belief memory per episode: {per_ep} bytes (float64, {model.N}^{model.ndim} cells); "
          f"largest batch whose beliefs fit in 2 GiB: {GIB // per_ep}")
    print(f"peak working memory of one step: {work:.0f} bytes per episode at batch "
          f"{args.batch}; largest batch with beliefs + step working memory in 2 GiB: "
          f"{int(GIB // (per_ep + work))}")
    print(f"at the end: {machine.load()}")


if __name__ == "__main__":
    main()
