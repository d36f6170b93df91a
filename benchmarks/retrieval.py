"""Retrieval latency of the ``qdrant`` memory: a batch of 10 queries, top-k, at 10 000 and
100 000 experiences, in qdrant-client's local mode (in memory, no server).

What is measured, per collection size N:

* **search**: ``MemoryStore.search`` — one batched ``query_batch_points`` request for the 10
  query vectors (top-k by cosine similarity, payloads returned), median and p95 over
  ``--repeats`` runs. This is the retriever's cost per loop step besides embedding.
* **numpy**: the same top-k as a float32 matrix product + argpartition on the same vectors, for
  scale (what an exact in-process search costs at best).
* **build**: storing N experiences (vectors given, so no embedding), once.

The stored vectors are random unit vectors (building a collection of 100 000 by embedding
scenarios would take most of an hour on two cores and change nothing in the search cost);
each stored point carries a payload of realistic size (a scenario and a reasoning text). The
queries are embedded with ``--queries`` (default ``minilm``: 10 real scenario texts through
all-MiniLM-L6-v2; its embedding time for the batch is reported on its own lines, with torch's
default thread count and with one thread) or are random unit vectors (``--queries random``).

Usage::

    python benchmarks/retrieval.py                       # N = 10 000 and 100 000, k = 3
    python benchmarks/retrieval.py --sizes 1000 10000 --k 5 --repeats 30
    python benchmarks/retrieval.py --compare-cosine      # also a Cosine-distance collection
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import warnings

import numpy as np

SCENARIO = ("Frame {frame}: the robot is at position ({x:.0f}, {y:.0f}). The odor concentration "
            "at the robot is {c:.2f}. The wind speed is {w:.2f} m/s and the wind blows toward "
            "{d:.0f} degrees. The plume concentration increases as you approach close to the "
            "source.")
REASONING = ("The concentration {c:.2f} is above the threshold 1.00, so the robot is inside the "
             "plume; moving against the wind leads toward the source. Response to user:#### 0")
DIM = 384


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def _time(fn, repeats: int) -> list[float]:
    fn()  # warm-up (first-call allocations, lazy imports)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _queries(kind: str, n: int,
             rng: np.random.Generator) -> tuple[np.ndarray, dict[str, list[float]] | None]:
    if kind == "random":
        q = rng.normal(size=(n, DIM)).astype(np.float32)
        return q / np.linalg.norm(q, axis=1, keepdims=True), None
    from oslkit_plugins.memory import make_embedder

    texts = [SCENARIO.format(frame=i, x=rng.uniform(0, 200), y=rng.uniform(-110, 110),
                             c=rng.uniform(0, 8), w=rng.uniform(0.3, 1.0), d=rng.uniform(0, 360))
             for i in range(n)]
    emb = make_embedder("minilm")
    times = {"torch default threads": _time(lambda: emb.embed(texts), 10)}
    # threads=1 sets torch's process-wide pool, so it is timed second
    one = make_embedder("minilm", {"threads": 1})
    times["threads=1"] = _time(lambda: one.embed(texts), 10)
    return one.embed(texts), times


def _payloads(n: int, rng: np.random.Generator):
    from oslkit.types import Experience

    c = rng.uniform(0, 8, n)
    return [Experience(SCENARIO.format(frame=i % 400, x=i % 200, y=(i % 220) - 110, c=c[i],
                                       w=0.5, d=350), REASONING.format(c=c[i]), 0,
                       {"trial": i // 400, "step": i % 400}) for i in range(n)]


def _build(n: int, rng: np.random.Generator):
    from oslkit_plugins.memory import StoreConfig, make_embedder, open_store

    # a stand-in embedder of the right dimension: the vectors are given, nothing is embedded
    emb = make_embedder("hashing", {"dim": DIM})
    store = open_store(StoreConfig(collection=f"bench{n}", embedder="hashing",
                                   embedder_options={"dim": DIM}), embedder=emb)
    vectors = rng.normal(size=(n, DIM)).astype(np.float32)
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
    exps = _payloads(n, rng)
    t0 = time.perf_counter()
    store.add(exps, vectors=vectors, ids=list(range(n)))
    return store, vectors, time.perf_counter() - t0


def _cosine_search(vectors: np.ndarray, queries: np.ndarray, k: int, repeats: int) -> list[float]:
    """The same search in a collection that declares distance Cosine (qdrant-client directly)."""
    from qdrant_client import QdrantClient, models

    client = QdrantClient(location=":memory:")
    client.create_collection("cos", vectors_config={"v": models.VectorParams(
        size=DIM, distance=models.Distance.COSINE)})
    for lo in range(0, len(vectors), 1024):
        client.upsert("cos", points=models.Batch(ids=list(range(lo, min(len(vectors), lo + 1024))),
                                                 vectors={"v": vectors[lo: lo + 1024].tolist()}),
                      wait=True)
    reqs = [models.QueryRequest(query=q, using="v", limit=k, with_payload=True)
            for q in queries.tolist()]
    times = _time(lambda: client.query_batch_points("cos", requests=reqs), repeats)
    client.close()
    return times


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    p.add_argument("--batch", type=int, default=10, help="queries per request (robots)")
    p.add_argument("--k", type=int, default=3)
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--queries", choices=("minilm", "random"), default="minilm")
    p.add_argument("--compare-cosine", action="store_true",
                   help="also time a collection with distance Cosine (qdrant re-normalises)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore", message="Local mode is not recommended")
    rng = np.random.default_rng(args.seed)

    from importlib.metadata import version

    out = sys.stdout
    out.write(f"# retrieval latency: batch of {args.batch} queries, top-{args.k}, qdrant-client "
              f"{version('qdrant-client')} local mode (in memory)\n")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    out.write(f"# {platform.machine()}, {os.cpu_count()} cores (load average {load:.1f} at "
              f"start), Python {platform.python_version()}, numpy {np.__version__}; "
              f"{args.repeats} repeats\n")
    queries, embed_times = _queries(args.queries, args.batch, rng)
    out.write(f"# stored vectors: random unit vectors ({DIM}-d) with realistic payloads; "
              f"queries: {'all-MiniLM-L6-v2 embeddings of scenario texts' if embed_times else 'random unit vectors'}\n\n")
    rows = []
    for n in args.sizes:
        store, vectors, build_s = _build(n, rng)
        search = _time(lambda: store.search(queries, args.k), args.repeats)
        got = [[h.id for h in row] for row in store.search(queries, args.k)]

        def brute() -> np.ndarray:
            sims = queries @ vectors.T
            top = np.argpartition(-sims, args.k, axis=1)[:, : args.k]
            return np.take_along_axis(top, np.argsort(-np.take_along_axis(sims, top, 1), 1), 1)

        assert got == brute().tolist(), "qdrant and numpy disagree on the top-k"
        numpy_t = _time(brute, args.repeats)
        cosine = _cosine_search(vectors, queries, args.k, args.repeats) if args.compare_cosine else None
        store.close()
        rows.append((n, build_s, search, numpy_t, cosine))

    out.write("| experiences | build (s) | search median (ms) | search p95 (ms) | per query (ms) "
              "| numpy top-k median (ms) |" + (" Cosine-distance median (ms) |" if args.compare_cosine else "") + "\n")
    out.write("|---:|---:|---:|---:|---:|---:|" + ("---:|" if args.compare_cosine else "") + "\n")
    for n, build_s, search, numpy_t, cosine in rows:
        med = statistics.median(search) * 1e3
        line = (f"| {n:,} | {build_s:.1f} | {med:.1f} | {_pct(search, 95) * 1e3:.1f} | "
                f"{med / args.batch:.1f} | {statistics.median(numpy_t) * 1e3:.2f} |")
        if cosine is not None:
            line += f" {statistics.median(cosine) * 1e3:.1f} |"
        out.write(line + "\n")
    if embed_times:
        out.write(f"\nembedding the {args.batch} query texts with all-MiniLM-L6-v2 (independent "
                  f"of the memory's size):\n")
        for label, times in embed_times.items():
            out.write(f"  {label}: median {statistics.median(times) * 1e3:.0f} ms, p95 "
                      f"{_pct(times, 95) * 1e3:.0f} ms\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
