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


#: the seed paper, as its rows name it (row.paper)
PAPER = "pkg://oslkit.seed_paper"
#: the repository's root (conf/row: the seed paper's row configs)
ROOT = Path(__file__).resolve().parents[2]


def paper_folder() -> Path:
    """The seed paper's package folder (its manifest and data file)."""
    import oslkit.seed_paper as seed

    return Path(seed.__file__).parent


def paper_data() -> dict:
    """The packaged data file, as YAML reads it."""
    import yaml

    return yaml.safe_load((paper_folder() / "paper_tables.yaml").read_text(encoding="utf-8"))


def copy_paper(target: Path) -> Path:
    """A copy of the seed paper as a folder of its own, its rows beside its manifest (a second
    paper, for a test to change)."""
    import shutil

    shutil.copytree(ROOT / "conf" / "row", target / "rows")
    shutil.copy(paper_folder() / "paper_tables.yaml", target / "paper_tables.yaml")
    manifest = (paper_folder() / "reproduction.yaml").read_text(encoding="utf-8")
    assert "rows: pkg://oslkit.conf/row\n" in manifest
    (target / "reproduction.yaml").write_text(
        manifest.replace("rows: pkg://oslkit.conf/row\n", "rows: rows\n"), encoding="utf-8")
    return target


def point_jobs(folder: Path, spec: str | Path) -> None:
    """Make the jobs of a folder rows of another paper (their config.yaml's row.paper)."""
    import yaml

    for config in folder.glob("*/config.yaml"):
        data = yaml.safe_load(config.read_text(encoding="utf-8"))
        if data.get("row"):
            data["row"]["paper"] = str(spec)
            config.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def set_row(job: Path, row_id: str, **config) -> None:
    """Make a job folder the job of another row (and set dotted config keys), as a test's
    stand-in for a run of that row: the numbers stay the folder's own summary.csv."""
    import yaml

    path = job / "config.yaml"
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    data["row"]["id"] = row_id
    for dotted, value in config.items():
        node = data
        *parents, last = dotted.split("__")
        for key in parents:
            node = node.setdefault(key, {})
        node[last] = value
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def published(data: dict, table: int) -> list[tuple[str, dict]]:
    """(label, row) of a table of the data file, labelled as the report labels them: the label
    columns' values, a number with its column's name ("DQN, 1000 training episodes")."""
    t = next(t for t in data["tables"] if t["id"] == table)
    label_columns = [c for c in t["columns"] if c not in ("sr", "sr_fraction", "td_m", "st_s")]
    out = []
    for r in t["rows"]:
        parts = [f"{r[c]} {c.replace('_', ' ')}" if isinstance(r[c], int) else str(r[c])
                 for c in label_columns if r.get(c) is not None]
        out.append((", ".join(parts), r))
    return out


def paper_cells(r: dict, trials: int | None = None) -> tuple[str, str, str]:
    """What the paper columns must say for a data-file row (``trials``: of a table that gives
    its success rate as a fraction)."""
    if "sr" in r:
        k, n = r["sr"]
        sr = f"{k}/{n} = {k / n:.2f}"
    else:
        sr = f"{round(r['sr_fraction'] * trials)}/{trials} = {r['sr_fraction']:.2f}"
    return sr, f"{r['td_m']:g}", f"{r['st_s']:g}"
