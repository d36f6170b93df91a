"""``python -m oslkit decision RUN_DIR [--trial T] [--step S]``: one recorded decision, readable."""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from oslkit.errors import OslkitError
from oslkit.recording import read_decisions


def format_decision(row: dict) -> str:
    """A recorded decision as text: scenario, memories with scores, prompt, replies, outcome."""
    wrap = lambda s, ind="    ": textwrap.indent(textwrap.fill(str(s), 96), ind)  # noqa: E731
    out = [f"trial {row['trial']}, step {row['step']}: action {row['action']} ({row['label']})"
           + ("  [FALLBACK]" if row.get("fallback") else ""),
           f"  heading {row['heading_rad']:.3f} rad, speed {row['speed_mps']:.3f} m/s"]
    if "scenario" in row:
        out += ["", "scenario:", wrap(row["scenario"])]
    if row.get("retrieved"):
        out += ["", f"retrieved experiences ({len(row['retrieved'])}):"]
        for i, r in enumerate(row["retrieved"], 1):
            out.append(f"  {i}. score {r['score']:.3f}, action {r['action']}")
            out.append(wrap(r["scenario"], "       "))
    if row.get("prompt"):
        out += ["", f"prompt ({len(row['prompt'])} messages):"]
        for m in row["prompt"]:
            out += [f"  [{m['role']}]", wrap(m["content"], "      ")]
    for i, reply in enumerate(row.get("replies") or [], 1):
        out += ["", f"reply {i}:", wrap(reply)]
    extras = {k: row[k] for k in ("decoded_by", "reasks", "latency_s", "prompt_tokens",
                                  "completion_tokens", "llm_error") if k in row}
    if extras:
        out += ["", "  " + ", ".join(f"{k}={v}" for k, v in extras.items())]
    return "\n".join(out)


def decision_command(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m oslkit decision",
                                     description="Print recorded decisions of a run readably.")
    parser.add_argument("run_dir", type=Path, help="a run folder holding decisions.jsonl")
    parser.add_argument("--trial", type=int, default=None)
    parser.add_argument("--step", type=int, default=None)
    parser.add_argument("--all", action="store_true", help="every matching decision, not just the first")
    args = parser.parse_args(argv)
    if not (args.run_dir / "decisions.jsonl").exists():
        raise OslkitError(f"{args.run_dir / 'decisions.jsonl'} does not exist: run an experiment "
                          "with a policy that records its decisions (policy=llm or knn) first")
    rows = read_decisions(args.run_dir, args.trial, args.step)
    if not rows:
        raise OslkitError(f"no decision of trial {args.trial}, step {args.step} in {args.run_dir}")
    for row in rows if args.all else rows[:1]:
        sys.stdout.write(format_decision(row) + "\n\n")
    return 0
