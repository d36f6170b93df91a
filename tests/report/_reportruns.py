"""Helpers shared by the report tests and their conftest (imported by file name, as
tests/memory's _memdata)."""

from __future__ import annotations

import os
import re
from pathlib import Path

#: trials per moth job and of the LLM run in the report tests' real run folders
MOTH_TRIALS = 6
LLM_TRIALS = 2


def report_env(cache_dir: Path) -> dict[str, str]:
    """A CLI subprocess's environment (as tests/conftest.py's cli_env): UTF-8, the test cache."""
    return {**os.environ, "PYTHONIOENCODING": "utf-8", "OSLKIT_CACHE_DIR": str(cache_dir),
            "NO_COLOR": "1", "PYTHONUNBUFFERED": "1"}


def md_tables(text: str) -> dict[str, list[dict[str, str]]]:
    """{section heading: rows as {column: cell}} of a Markdown report."""
    out: dict[str, list[dict[str, str]]] = {}
    heading, header = "", None
    for line in text.splitlines():
        if line.startswith("## "):
            heading, header = line[3:], None
        elif line.startswith("|") and not line.startswith("|---"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            if header is None:
                header = cells
            else:
                out.setdefault(heading, []).append(dict(zip(header, cells)))
        elif not line.startswith("|"):
            header = None if not line.strip() else header
    return out


def section(tables: dict, number: int) -> list[dict[str, str]]:
    return next(rows for title, rows in tables.items() if title.startswith(f"Table {number}:"))
