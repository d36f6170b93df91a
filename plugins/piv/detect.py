"""Which PIV format a file holds, decided from its content (magic bytes, header text).

The suffix is only a tie-breaker (a binary file that fails every content test but is named
``.vc7`` is handed to the DaVis reader, which then reports what is wrong with it).
"""

from __future__ import annotations

import re
import struct
import zipfile
from enum import Enum
from pathlib import Path

from oslkit.extras import require

from .errors import PivFileError, PivFormatError
from .text import NUMBER_ROW, detect_decimal

__all__ = ["PivFormat", "SUPPORTED", "detect_format"]


class PivFormat(str, Enum):
    """The formats the loaders read (``auto``: detect from the content)."""

    auto = "auto"
    insight = "insight"        # TSI Insight .vec (Tecplot point format)
    davis_vc7 = "davis_vc7"    # LaVision DaVis binary vector buffer (.vc7)
    davis_txt = "davis_txt"    # LaVision DaVis text export (#DaVis header)
    openpiv = "openpiv"        # OpenPIV .txt / .vec columns
    pivlab = "pivlab"          # PIVlab .mat (session or export; v5/v7 or v7.3 HDF5)
    npz = "npz"                # oslkit NumPy layout
    netcdf = "netcdf"          # oslkit netCDF layout (netCDF-3, or netCDF-4/HDF5)


#: one line per format, for error messages and ``--help``
SUPPORTED = {
    PivFormat.insight: "TSI Insight .vec (Tecplot header with VARIABLES= and ZONE I=, J=)",
    PivFormat.davis_vc7: "LaVision DaVis .vc7 vector buffer (via lvpyio)",
    PivFormat.davis_txt: "LaVision DaVis text export (first line '#DaVis … 2D-vector …')",
    PivFormat.openpiv: "OpenPIV .txt/.vec (columns x y u v [flags|mask|sig2noise] [mask])",
    PivFormat.pivlab: "PIVlab .mat (MATLAB v5/v7 or v7.3/HDF5; session or export)",
    PivFormat.npz: "oslkit .npz layout (arrays x, y, u, v[, valid, c])",
    PivFormat.netcdf: "oslkit netCDF layout (netCDF-3 or netCDF-4; variables x, y, u, v[, valid])",
}

_HDF5 = b"\x89HDF\r\n\x1a\n"


def supported_list() -> str:
    return "; ".join(f"{f.value}: {text}" for f, text in SUPPORTED.items())


def detect_format(path: str | Path) -> PivFormat:
    """The format of ``path`` from its content; PivFormatError when it is none we read."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(8192)
    except IsADirectoryError:
        raise PivFormatError(f"{path} is a folder, not a file") from None
    except OSError as exc:
        raise PivFileError(path, f"cannot read the file ({exc.strerror or exc})") from None
    if not head:
        raise PivFileError(path, "the file is empty")
    fmt = _binary(path, head) or _text(path, head) or _davis_header(head, path.suffix.lower())
    if fmt is None:
        kind = "binary" if b"\x00" in head else "text"
        raise PivFormatError(f"{path}: unsupported format (a {kind} file that matches none of "
                             f"the PIV formats read here). Supported formats: {supported_list()}")
    return fmt


def _binary(path: Path, head: bytes) -> PivFormat | None:
    if head.startswith(b"MATLAB 5.0 MAT-file"):
        return PivFormat.pivlab
    if head.startswith(_HDF5) or (head.startswith(b"MATLAB 7.3 MAT-file") and
                                  head[512:520] == _HDF5):
        return _hdf5_kind(path)
    if head[:4] in (b"CDF\x01", b"CDF\x02"):
        return PivFormat.netcdf
    if head.startswith(b"PK\x03\x04"):
        try:
            with zipfile.ZipFile(path) as z:
                names = set(z.namelist())
        except (zipfile.BadZipFile, OSError):
            # a damaged archive: let the npz reader say so, naming the file
            return PivFormat.npz if path.suffix.lower() == ".npz" else None
        return PivFormat.npz if {"u.npy", "v.npy"} <= names else None
    return None


def _hdf5_kind(path: Path) -> PivFormat | None:
    h5py = require("h5py", by="reading an HDF5 PIV file")

    try:
        with h5py.File(path, "r") as f:
            keys = set(f.keys())
    except OSError:
        # truncated HDF5: hand it to the reader its suffix suggests, which reports the damage
        return PivFormat.pivlab if path.suffix.lower() == ".mat" else PivFormat.netcdf
    if keys & {"resultslist", "u_original", "u_filtered"}:
        return PivFormat.pivlab
    if {"x", "y", "u", "v"} <= keys:
        return PivFormat.netcdf
    return None


def _text(path: Path, head: bytes) -> PivFormat | None:
    if b"\x00" in head:
        return None
    text = head.decode("utf-8", "replace").lstrip("\ufeff")
    stripped = text.lstrip()
    upper = stripped[:4096].upper()
    if re.match(r"#\s*DAVIS\b", upper):
        return PivFormat.davis_txt
    if (upper.startswith("TITLE") or upper.startswith("VARIABLES")) and "VARIABLES" in upper:
        return PivFormat.insight
    lines = [ln for ln in text.splitlines()[:50] if ln.strip()]
    data = [ln for ln in lines if not ln.lstrip().startswith("#")]
    # the last line of the sample may be cut; judge by the complete ones
    sample = data[:-1] if len(data) > 1 else data
    if sample and _number_rows(path, sample[:20]):
        return PivFormat.openpiv
    return None


def _number_rows(path: Path, lines: list[str]) -> bool:
    """Whether every line is a row of at least four numbers, written with the decimal separator
    of the lines (with a decimal comma, commas do not separate numbers)."""
    try:
        rows = [NUMBER_ROW[detect_decimal(path, "\n".join(lines))]]
    except PivFileError:  # numbers in both styles: the reader names the line that mixes them
        rows = list(NUMBER_ROW.values())
    return all(any(rx.match(ln) for rx in rows) for ln in lines)


def _davis_header(head: bytes, suffix: str) -> PivFormat | None:
    """A DaVis buffer header: int16 version, pack type, buffer format, sparse flag; int32
    sizeX, sizeY, sizeZ, frames (the DaVis 7 ``BufferFormat`` struct, little-endian)."""
    if len(head) >= 24:
        version, pack, fmt, sparse = struct.unpack_from("<4h", head, 0)
        nx, ny, nz, nf = struct.unpack_from("<4i", head, 8)
        if (0 <= version < 64 and 0 <= pack < 16 and -16 < fmt < 64 and sparse in (0, 1)
                and 0 < nx < 1 << 17 and 0 < ny < 1 << 17 and 0 < nz < 1 << 12 and 0 < nf < 1 << 16):
            return PivFormat.davis_vc7
    if b"\x00" in head and suffix in (".vc7", ".im7", ".imx", ".vec7"):
        return PivFormat.davis_vc7
    return None
