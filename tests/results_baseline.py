"""The results baseline: fixed-seed commands whose trials must not change unless a change means
to change them.

``python tests/results_baseline.py --write [NAME …]`` runs the commands and stores each one's
``trials.csv`` under ``tests/data/results_baseline/`` (and the SHA-256 of its ``steps.csv`` in
``steps.sha256.json``); ``tests/test_results_baseline.py`` runs them again and compares. Rewrite
the baseline only for a change that means to alter results, and say how and why in its commit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
DATA = HERE / "data" / "results_baseline"
PIV = Path(os.environ.get("OSLKIT_PIV_DATA", HERE.parent.parent / "shared" / "data" / "piv"))

#: name → the command's overrides (each experiment at its own trial count and seeds)
CASES: dict[str, list[str]] = {
    "original_moth": ["+experiment=original_moth"],
    "flipped_moth": ["+experiment=flipped_moth"],
    "moth_alternate": ["+experiment=original_moth", "policy=moth_alternate"],
    "jet_moth": ["+experiment=jet_moth", f"plume_source.path={PIV / 'pivmat_jet'}"],
    "filament_moth": ["+experiment=filament_moth"],
    "arena_moth": ["+experiment=arena_moth"],
    # the LLM pipeline end to end (encoder, Qdrant memory, prompts, decoder) with the scripted
    # backend answering the moth rule; a memory of its own with the hashing embedder, so that
    # it builds in seconds
    "flipped_3shot_scripted": ["+experiment=flipped_3shot", "llm_backend=scripted",
                               "llm_backend.mode=threshold", "retriever.embedder=hashing",
                               "~retriever.embedder_options.threads",
                               "retriever.path=${cache_dir}/memory/baseline_hashing",
                               "episode.decision_period_steps=5"],
    # a short DQN training (into this cache) and the evaluation of its snapshot: torch's CPU
    # kernels may round differently on another instruction set, so the test compares it only
    # where the baseline was written on this kind of CPU (see MACHINE_DEPENDENT)
    "dqn_original_short": ["+experiment=dqn_original", "policy.episodes=40", "episode.trials=30"],
}

#: cases whose numbers depend on the CPU's instruction set (torch kernels)
MACHINE_DEPENDENT = {"dqn_original_short"}


def cpu_signature() -> str:
    """The CPU's instruction-set flags, hashed: where torch's kernels may round differently."""
    try:
        flags = next(ln for ln in Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("flags"))
    except (OSError, StopIteration):
        flags = ""
    import platform

    return hashlib.sha256(f"{platform.machine()} {flags}".encode()).hexdigest()[:16]


def run_case(name: str, out: Path, cache_dir: Path, env: dict[str, str] | None = None) -> Path:
    """Run case ``name`` into ``out``; returns the run folder."""
    argv = [sys.executable, "-m", "oslkit", *CASES[name], "output.plot=false",
            "output.progress=false", f"hydra.run.dir={out}", f"cache_dir={cache_dir}"]
    done = subprocess.run(argv, capture_output=True, text=True, env=env or dict(os.environ))
    if done.returncode != 0:
        raise RuntimeError(f"{name} failed ({done.returncode}): "
                           f"{(done.stdout + done.stderr)[-2000:]}")
    return out


def steps_digest(run_dir: Path) -> str:
    return hashlib.sha256((run_dir / "steps.csv").read_bytes()).hexdigest()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="store the results as the baseline")
    parser.add_argument("--cache-dir", default=str(Path.home() / ".cache" / "oslkit-baseline"))
    parser.add_argument("--out", default="/tmp/oslkit-baseline-runs")
    parser.add_argument("names", nargs="*", default=list(CASES))
    args = parser.parse_args()
    digests_path = DATA / "steps.sha256.json"
    digests = json.loads(digests_path.read_text()) if digests_path.exists() else {}
    changed = 0
    for name in args.names:
        run_dir = run_case(name, Path(args.out) / name, Path(args.cache_dir))
        trials = (run_dir / "trials.csv").read_text(encoding="utf-8")
        expected = DATA / f"{name}.trials.csv"
        same = expected.exists() and expected.read_text(encoding="utf-8") == trials
        same_steps = digests.get(name) == steps_digest(run_dir)
        print(f"{name}: trials.csv {'identical' if same else 'DIFFERENT'}, steps.csv "
              f"{'identical' if same_steps else 'DIFFERENT'}")
        changed += not (same and same_steps)
        if args.write:
            DATA.mkdir(parents=True, exist_ok=True)
            expected.write_text(trials, encoding="utf-8")
            digests[name] = steps_digest(run_dir)
    if args.write:
        digests["cpu_signature"] = cpu_signature()
        digests_path.write_text(json.dumps(digests, indent=2, sort_keys=True) + "\n")
    return 0 if args.write or not changed else 1


if __name__ == "__main__":
    sys.exit(main())
