"""Run one benchmark script against an older commit and against the working tree, in turns.

Speed goals are ratios against a baseline measured in the same run, because these machines
differ twofold from one to the next and a shared core makes wall time noisy. This script checks
the older commit out into a temporary git worktree and runs the *same* benchmark script (the
working tree's) with the library imported from the old tree, then from the working tree,
alternating for ``--rounds`` rounds, and prints every run's table and the best figure of each
side for the rows it finds.

Usage::

    python benchmarks/compare_commits.py --base 737b8b1 --rounds 3 -- \\
        benchmarks/loop_throughput.py --batches 1024 --records both

The old tree is imported through ``PYTHONPATH`` (the checkout first, a folder with
``oslkit_plugins -> <old>/plugins`` and ``<old>/oslkit/conf -> ../conf``, as the editable
install maps them), so the old code runs under the installed entry points: a plugin module the
installed metadata names but the old tree lacks gets an empty stand-in there.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROW = re.compile(r"(?m)^\s*(\d+)\s+(on|off)\s+[\d,]+\s+\d+\s+[\d.]+\s+([\d,]+)\s+([\d,]+)\s+([\d,]+)\s+([\d,]+)")


def old_tree(base: str, where: Path) -> dict[str, str]:
    """Check ``base`` out at ``where``; the environment that imports oslkit from it."""
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(where), base],
                   check=True, capture_output=True)
    (where / "oslkit" / "conf").symlink_to(where / "conf")
    shim = where.parent / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "oslkit_plugins").symlink_to(where / "plugins")
    for ep in importlib.metadata.entry_points(group="oslkit"):
        module = ep.value.split(":")[0].split(".", 1)[1].replace(".", "/")
        if not ((where / "plugins" / f"{module}.py").exists()
                or (where / "plugins" / module).is_dir()):
            (where / "plugins" / f"{module}.py").write_text('"""stand-in (compare_commits)"""\n')
    return {**os.environ, "PYTHONPATH": f"{where}{os.pathsep}{shim}"}


def run(script: list[str], env: dict[str, str], cwd: Path) -> str:
    done = subprocess.run([sys.executable, *script], env=env, cwd=cwd, capture_output=True,
                          text=True)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    return done.stdout


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", required=True, help="the older commit")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("script", nargs=argparse.REMAINDER,
                        help="-- the benchmark script and its arguments")
    args = parser.parse_args()
    script = [a for a in args.script if a != "--"]
    script[0] = str((ROOT / script[0]).resolve()) if not Path(script[0]).is_absolute() else script[0]
    best: dict[tuple[str, str, str], float] = {}
    with tempfile.TemporaryDirectory(prefix="oslkit-compare-") as tmp:
        where = Path(tmp) / "old"
        envs = {"base": old_tree(args.base, where), "new": dict(os.environ)}
        cwds = {"base": where, "new": ROOT}
        try:
            for k in range(args.rounds):
                for side in ("base", "new"):
                    out = run(script, envs[side], cwds[side])
                    print(f"## round {k + 1}, {side} ({args.base if side == 'base' else 'working tree'})")
                    print(out, flush=True)
                    for m in ROW.finditer(out):
                        wall, cpu = float(m.group(3).replace(",", "")), float(m.group(6).replace(",", ""))
                        for what, value in (("wall", wall), ("cpu", cpu)):
                            key = (side, f"batch {m.group(1)} records {m.group(2)}", what)
                            best[key] = max(best.get(key, 0.0), value)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(where)],
                           capture_output=True)
    rows = sorted({(row, what) for _, row, what in best})
    if rows:
        print("# best over the rounds: working tree / base")
        for row, what in rows:
            b, n = best.get(("base", row, what)), best.get(("new", row, what))
            if b and n:
                print(f"{row} ({what} steps/s): base {b:,.0f}, new {n:,.0f}, ratio {n / b:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
