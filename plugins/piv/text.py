"""Reading numeric tables from text exports, with errors that name the offending line."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .errors import PivFileError

__all__ = ["read_text", "parse_table", "split_row"]

_SPLIT = re.compile(r"[,;\s]+")


def read_text(path: Path) -> str:
    """The file as text (UTF-8, falling back to Latin-1 for old exports)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise PivFileError(path, f"cannot read the file ({exc.strerror or exc})") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def split_row(line: str) -> list[str]:
    """Split a data row on commas, semicolons, tabs or spaces."""
    return [t for t in _SPLIT.split(line.strip()) if t]


def parse_table(path: Path, lines: list[str], first_line_no: int, n_columns: int | None = None,
                min_columns: int = 4) -> np.ndarray:
    """Parse data rows into a float array (rows, columns).

    ``lines`` are the data lines, the first being line ``first_line_no`` (1-based) of the file.
    Blank lines are skipped. Every row must have the same number of numbers (``n_columns`` if
    given, else that of the first row, at least ``min_columns``); a row that does not raises
    PivFileError naming its line.
    """
    rows: list[list[str]] = []
    numbers: list[int] = []
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        rows.append(split_row(line))
        numbers.append(first_line_no + k)
    if not rows:
        raise PivFileError(path, "the file holds no data rows (it is empty or truncated)")
    width = n_columns if n_columns is not None else len(rows[0])
    if width < min_columns:
        raise PivFileError(path, f"expected at least {min_columns} numbers per row, found "
                                 f"{width}", line=numbers[0])
    try:
        # the fast path: every row has `width` numbers
        if all(len(r) == width for r in rows):
            return np.array(rows, dtype=np.float64)
    except ValueError:
        pass
    for r, no in zip(rows, numbers):
        if len(r) != width:
            raise PivFileError(path, f"expected {width} numbers, found {len(r)}: "
                                     f"{' '.join(r)[:80]!r} (a truncated or corrupt row)", line=no)
        for token in r:
            try:
                float(token)
            except ValueError:
                raise PivFileError(path, f"{token[:40]!r} is not a number", line=no) from None
    raise PivFileError(path, "the data rows cannot be parsed")  # pragma: no cover
