"""TSI Insight ``.vec`` (Tecplot point format): a header, then ``x, y, u, v, CHC[, …]`` rows.

The header (one line or several) holds ``VARIABLES="X mm", "Y mm", "U m/s", "V m/s", "CHC"``,
``DATASETAUXDATA`` items (``MicrometersPerPixelX``, ``MicrosecondsPerDeltaT``, …) and
``ZONE I=<nx>, J=<ny>``. A vector is valid where CHC > 0 (Insight writes −1, −2, −3 … for
vectors that failed validation or were not computed).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .errors import PivFileError
from .raw import RawFrame, grid_from_points
from .text import data_block, detect_decimal, parse_number, parse_table, read_text
from .units import normalise_length_unit, normalise_velocity_unit

__all__ = ["read_insight", "parse_header"]

_AUX = re.compile(r'DATASETAUXDATA\s+(\w+)\s*=\s*"([^"]*)"', re.I)
_VARS = re.compile(r'VARIABLES\s*=\s*((?:"[^"]*"\s*,?\s*)+)', re.I)
_ZONE_I = re.compile(r"\bI\s*=\s*(\d+)", re.I)
_ZONE_J = re.compile(r"\bJ\s*=\s*(\d+)", re.I)


def _is_data(line: str) -> bool:
    s = line.lstrip()
    return bool(s) and (s[0].isdigit() or s[0] in "+-.")


def parse_header(path: Path, header: str) -> tuple[list[tuple[str, str]], dict[str, str],
                                                   int | None, int | None]:
    """([(name, unit)], aux data, I, J) of a Tecplot header."""
    m = _VARS.search(header)
    if not m:
        raise PivFileError(path, "the Tecplot header has no VARIABLES= list", line=1,
                           field="VARIABLES")
    variables = []
    for item in re.findall(r'"([^"]*)"', m.group(1)):
        parts = item.replace("[", " ").replace("]", " ").split()
        variables.append((parts[0] if parts else item, " ".join(parts[1:])))
    aux = {k: v for k, v in _AUX.findall(header)}
    zone = header[header.upper().find("ZONE"):] if "ZONE" in header.upper() else ""
    i = _ZONE_I.search(zone)
    j = _ZONE_J.search(zone)
    return variables, aux, int(i.group(1)) if i else None, int(j.group(1)) if j else None


def read_insight(path: Path) -> list[RawFrame]:
    text = read_text(path)
    # the header is the first few lines; only they are split (the data is parsed as one block)
    head_lines = text[:65536].splitlines()
    n_header = next((k for k, ln in enumerate(head_lines) if _is_data(ln)), len(head_lines))
    header = " ".join(head_lines[:n_header])
    variables, aux, ni, nj = parse_header(path, header)
    names = [n.lower() for n, _ in variables]
    if len(variables) < 4:
        raise PivFileError(path, f"expected at least x, y, u, v in VARIABLES, found {names}",
                           line=1, field="VARIABLES")
    block = data_block(text, n_header)
    decimal = detect_decimal(path, block, n_header + 1)  # the aux values are written alike
    data = parse_table(path, block, n_header + 1, n_columns=len(variables), decimal=decimal)
    if ni and nj and len(data) != ni * nj:
        raise PivFileError(path, f"the header announces ZONE I={ni}, J={nj} = {ni * nj} vectors "
                                 f"but the file holds {len(data)} data rows"
                                 + (" (the file is truncated)" if len(data) < ni * nj else ""),
                           line=n_header + len(data))
    cols = {f"c{k}": data[:, k] for k in range(data.shape[1])}
    gx, gy, grid = grid_from_points(path, data[:, 0], data[:, 1], cols)
    chc_k = names.index("chc") if "chc" in names else None
    valid = grid[f"c{chc_k}"] > 0 if chc_k is not None else np.ones(grid["c2"].shape, bool)
    scalars = {variables[k][0]: grid[f"c{k}"] for k in range(4, len(variables))}
    length_unit = normalise_length_unit(variables[0][1] or aux.get("LengthUnit"))
    velocity_unit = normalise_velocity_unit(variables[2][1])
    um_px = aux.get("MicrometersPerPixelX")
    us_dt = aux.get("MicrosecondsPerDeltaT")
    try:
        pixel_m = parse_number(um_px, decimal) * 1e-6 if um_px else None
        dt = parse_number(us_dt, decimal) * 1e-6 if us_dt else None
    except ValueError:
        raise PivFileError(path, f"unreadable DATASETAUXDATA value {um_px!r} / {us_dt!r}",
                           line=1, field="MicrometersPerPixelX/MicrosecondsPerDeltaT") from None
    frame = RawFrame(path, gx, gy, grid["c2"], grid["c3"], valid, length_unit, velocity_unit,
                     scalars, pixel_size_m=pixel_m or None, time_step_s=dt or None,
                     attrs={"software": "TSI Insight", "aux": aux})
    return [frame]
