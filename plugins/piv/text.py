"""Reading numeric tables from text exports, with errors that name the offending line.

Exports written on a locale with a decimal comma (LaVision DaVis, TSI Insight or a spreadsheet
on a German system) are read too: :func:`detect_decimal` tells the decimal separator from the
data block, and every reader parses with it.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import NoReturn

import numpy as np

from .errors import PivFileError

__all__ = ["NUMBER_ROW", "data_block", "detect_decimal", "is_number", "parse_number",
           "parse_table", "read_text", "split_row"]

#: field separators with a decimal point, and with a decimal comma (which cannot separate)
_SPLIT = {".": re.compile(r"[,;\s]+"), ",": re.compile(r"[;\s]+")}
#: a comma that separates fields: not between two digits, or one of two in a token
_SEPARATOR_COMMA = re.compile(r",(?:(?!\d)|(?<![0-9],)|[^\s;,]*,)")
_DIGIT_COMMA = re.compile(r"\d,\d")
_LOOSE_COMMA = re.compile(r",(?!\d)|(?<!\d),")
_TOKEN = re.compile(r"[^\s;]*")
_ALLOWED = ("a file must use one decimal separator throughout: a point (fields separated by "
            "commas, semicolons, tabs or spaces) or a comma (fields separated by tabs, spaces "
            "or semicolons, never by commas)")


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


def split_row(line: str, decimal: str = ".") -> list[str]:
    """The fields of a data row as written: split on commas, semicolons, tabs or spaces, or,
    with ``decimal=","``, on semicolons, tabs or spaces only."""
    return [t for t in _SPLIT[decimal].split(line.strip()) if t]


def parse_number(token: str, decimal: str = ".") -> float:
    """``token`` as a float (ValueError if it is none), read with the given decimal separator."""
    return float(token.replace(",", ".") if decimal == "," else token)


def is_number(token: str, decimal: str = ".") -> bool:
    """Whether :func:`parse_number` reads ``token``."""
    try:
        parse_number(token, decimal)
        return True
    except ValueError:
        return False


def _number_row(point: str, separators: str) -> re.Pattern[str]:
    num = rf"[-+]?(?:(?:\d+(?:{point}\d*)?|{point}\d+)(?:[eE][-+]?\d+)?|nan|inf(?:inity)?)"
    return re.compile(rf"^\s*{num}(?:[{separators}]+{num}){{3,}}[{separators}]*$", re.I)


#: by decimal separator, a regex matching a row of at least four numbers written with it
NUMBER_ROW = {".": _number_row(r"\.", r"\s,;"), ",": _number_row(",", r"\s;")}


def data_block(text: str, start: int) -> str:
    """The text from line ``start`` (0-based) on, without splitting the whole file."""
    idx = 0
    for _ in range(start):
        nxt = text.find("\n", idx)
        if nxt < 0:
            return ""
        idx = nxt + 1
    return text[idx:]


def detect_decimal(path: Path, block: str, first_line_no: int = 1) -> str:
    """The decimal separator (``"."`` or ``","``) of the data rows in ``block``.

    ``block``'s first line is line ``first_line_no`` (1-based) of ``path``. A comma is a
    decimal comma only if no comma in the block separates fields: every comma sits between two
    digits and no field (separated by tabs, spaces or semicolons) holds two. A block that uses
    a decimal point and a decimal comma, or commas as both decimals and separators, raises
    PivFileError naming the line.
    """
    if "," not in block:
        return "."
    sep = _SEPARATOR_COMMA.search(block)
    if sep is None:  # every comma is a decimal comma; any point is the other style
        point = block.find(".")
        if point >= 0:
            _mixed(path, block, first_line_no, block.find(","), point)
        return ","
    row_start = block.rfind("\n", 0, sep.start()) + 1
    earlier = block.find(",", 0, row_start)
    if earlier >= 0:  # a row of decimal commas before the first comma-separated row
        _mixed(path, block, first_line_no, earlier, sep.start())
    row_end = block.find("\n", sep.start())
    row = block[row_start:row_end if row_end >= 0 else len(block)]
    digit_comma = _DIGIT_COMMA.search(row)
    if digit_comma and "." not in row and _LOOSE_COMMA.search(row):
        token = _token_at(block, row_start + digit_comma.start() + 1)
        raise PivFileError(path, f"{token[:40]!r} uses commas both between digits and as field "
                                 f"separators, so oslkit cannot tell the decimal separator; "
                                 f"{_ALLOWED}", line=_line_no(block, first_line_no, row_start))
    return "."


def _line_no(block: str, first_line_no: int, pos: int) -> int:
    return first_line_no + block.count("\n", 0, pos)


def _token_at(block: str, pos: int) -> str:
    """The field (between tabs, spaces, semicolons or line ends) around ``block[pos]``."""
    start = max(block.rfind(c, 0, pos) for c in " \t;\n") + 1
    return _TOKEN.match(block, start).group()


def _mixed(path: Path, block: str, first_line_no: int, comma: int, other: int) -> NoReturn:
    """Raise the error for a block whose decimal comma at ``comma`` meets, at ``other``, a
    decimal point or a comma that separates fields."""
    comma_token, other_token = _token_at(block, comma)[:40], _token_at(block, other)[:40]
    point = block[other] == "."
    if point and "," in other_token:
        raise PivFileError(path, f"{other_token!r} holds both a point and a comma, so oslkit "
                                 f"cannot tell the decimal separator (a thousands separator?); "
                                 f"{_ALLOWED}", line=_line_no(block, first_line_no, other))
    styles = {comma: ("has", f"a decimal comma ({comma_token!r})"),
              other: ("has", f"a decimal point ({other_token!r})") if point else
                     ("uses", f"commas as field separators ({other_token!r})")}
    first, later = sorted(styles)
    first_no, later_no = (_line_no(block, first_line_no, p) for p in (first, later))
    if first_no == later_no:
        found = f"mixes {styles[first][1]} and {styles[later][1]}"
    else:
        found = f"{' '.join(styles[later])} but line {first_no} {' '.join(styles[first])}"
    raise PivFileError(path, f"this line {found}; {_ALLOWED}", line=later_no)


def parse_table(path: Path, block: str, first_line_no: int, n_columns: int | None = None,
                min_columns: int = 4, decimal: str = "auto") -> np.ndarray:
    """Parse data rows into a float array (rows, columns).

    ``block`` is the text of the data rows, its first line being line ``first_line_no``
    (1-based) of the file. Blank lines are skipped. Every row must have the same number of
    numbers (``n_columns`` if given, else that of the first row, at least ``min_columns``); a
    row that does not raises PivFileError naming its line. ``decimal`` is the decimal
    separator, ``"."``, ``","`` or ``"auto"`` (:func:`detect_decimal`).
    """
    body = block.strip()
    if not body:
        raise PivFileError(path, "the file holds no data rows (it is empty or truncated)")
    if decimal == "auto":
        decimal = detect_decimal(path, block, first_line_no)
    lead = block[: len(block) - len(block.lstrip())].count("\n")  # blank lines before the data
    first = body.split("\n", 1)[0]
    width = n_columns if n_columns is not None else len(split_row(first, decimal))
    if width < min_columns:
        raise PivFileError(path, f"expected at least {min_columns} numbers per row, found "
                                 f"{width}", line=first_line_no + lead)
    # The fast path: parse everything at once in C and check the count; any irregularity sends
    # us to the line-by-line scan, which names the offending line.
    n_rows = body.count("\n") + 1
    if "\n\n" not in body and "\n\r\n" not in body:
        flat = body.replace(",", ".") if decimal == "," else body.replace(",", " ")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                values = np.fromstring(flat.replace(";", " "), sep=" ")
            except (ValueError, DeprecationWarning):
                values = None
        if values is not None and values.size == n_rows * width:
            return values.reshape(n_rows, width)
    rows = []
    offset = 0
    for k, line in enumerate(block.splitlines(keepends=True)):
        at, offset = offset, offset + len(line)
        if not line.strip():
            continue
        r = split_row(line, decimal)
        no = first_line_no + k
        if len(r) != width:
            _check_row_style(path, block, first_line_no, at, line, no, decimal)
            raise PivFileError(path, f"expected {width} numbers, found {len(r)}: "
                                     f"{' '.join(r)[:80]!r} (a truncated or corrupt row)", line=no)
        try:
            rows.append([parse_number(t, decimal) for t in r])
        except ValueError:
            bad = next(t for t in r if not is_number(t, decimal))
            raise PivFileError(path, f"{bad[:40]!r} is not a number", line=no) from None
    return np.array(rows, dtype=np.float64)


def _check_row_style(path: Path, block: str, first_line_no: int, at: int, line: str, no: int,
                     decimal: str) -> None:
    """Raise the mixed-style error if ``line`` (line ``no``, at ``block[at]``; its count is
    wrong) is written with decimal commas in a block whose commas separate fields."""
    if decimal != "." or detect_decimal(path, line, no) != ",":
        return
    sep = _SEPARATOR_COMMA.search(block)
    if sep is not None:
        _mixed(path, block, first_line_no, at + line.find(","), sep.start())
