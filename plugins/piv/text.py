"""Reading numeric tables from text exports, with errors that name the offending line."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from .errors import PivFileError

__all__ = ["data_block", "parse_table", "read_text", "split_row"]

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


def data_block(text: str, start: int) -> str:
    """The text from line ``start`` (0-based) on, without splitting the whole file."""
    idx = 0
    for _ in range(start):
        nxt = text.find("\n", idx)
        if nxt < 0:
            return ""
        idx = nxt + 1
    return text[idx:]


def parse_table(path: Path, block: str, first_line_no: int, n_columns: int | None = None,
                min_columns: int = 4) -> np.ndarray:
    """Parse data rows into a float array (rows, columns).

    ``block`` is the text of the data rows, its first line being line ``first_line_no``
    (1-based) of the file. Blank lines are skipped. Every row must have the same number of
    numbers (``n_columns`` if given, else that of the first row, at least ``min_columns``); a
    row that does not raises PivFileError naming its line.
    """
    body = block.strip()
    if not body:
        raise PivFileError(path, "the file holds no data rows (it is empty or truncated)")
    lead = block[: len(block) - len(block.lstrip())].count("\n")  # blank lines before the data
    first = body.split("\n", 1)[0]
    width = n_columns if n_columns is not None else len(split_row(first))
    if width < min_columns:
        raise PivFileError(path, f"expected at least {min_columns} numbers per row, found "
                                 f"{width}", line=first_line_no + lead)
    # The fast path: parse everything at once in C and check the count; any irregularity sends
    # us to the line-by-line scan, which names the offending line.
    n_rows = body.count("\n") + 1
    if "\n\n" not in body and "\n\r\n" not in body:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                values = np.fromstring(body.replace(",", " ").replace(";", " "), sep=" ")
            except (ValueError, DeprecationWarning):
                values = None
        if values is not None and values.size == n_rows * width:
            return values.reshape(n_rows, width)
    rows = []
    for k, line in enumerate(block.splitlines()):
        if not line.strip():
            continue
        r = split_row(line)
        no = first_line_no + k
        if len(r) != width:
            raise PivFileError(path, f"expected {width} numbers, found {len(r)}: "
                                     f"{' '.join(r)[:80]!r} (a truncated or corrupt row)", line=no)
        try:
            rows.append([float(t) for t in r])
        except ValueError:
            bad = next(t for t in r if not _is_float(t))
            raise PivFileError(path, f"{bad[:40]!r} is not a number", line=no) from None
    return np.array(rows, dtype=np.float64)


def _is_float(token: str) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False
