"""``python -m oslkit report DIR``: (re)build the report of a run or sweep folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["main"]


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m oslkit report",
        description="Write report.md and a self-contained report.html into a run folder or a "
                    "sweep folder (also an interrupted one): the paper's claims checked, our "
                    "rows beside its tables, success rates, trajectories, and the LLM's "
                    "decisions. The paper is the one the jobs' rows name (row.paper).")
    parser.add_argument("folder", type=Path, help="a run folder or a sweep (multirun) folder")
    parser.add_argument("--title", help="the report's title")
    parser.add_argument("--paper", metavar="PAPER",
                        help="also set this paper beside the jobs: pkg://package or a folder "
                             "holding its reproduction.yaml, data file and row configs")
    parser.add_argument("--trials", type=int, default=3, metavar="N",
                        help="trials drawn per job in the trajectory figures (default 3)")
    parser.add_argument("--no-maps", action="store_true",
                        help="draw trajectories without the concentration map (faster)")
    args = parser.parse_args(argv)
    from . import build_report

    start = time.perf_counter()
    paths = build_report(args.folder, title=args.title, paper=args.paper,
                         trials_per_panel=max(1, args.trials), maps=not args.no_maps)
    sys.stdout.write(f"report: {paths.html}\n        {paths.md}\n"
                     f"(built in {time.perf_counter() - start:.1f} s)\n")
    return 0
