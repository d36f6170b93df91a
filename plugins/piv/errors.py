"""Errors the PIV loaders report: each names the file and, where it applies, the line or field.

All derive from :class:`oslkit.errors.OslkitError`, so the command line prints the message and
exits with status 2, without a traceback.
"""

from __future__ import annotations

from pathlib import Path

from oslkit.errors import ConfigError, OslkitError

__all__ = ["PivConfigError", "PivDataError", "PivError", "PivFileError", "PivFormatError",
           "PivSeriesError"]


class PivError(OslkitError):
    """Base of every PIV loading error."""


class PivFormatError(PivError):
    """A file whose content is none of the supported PIV formats."""


class PivFileError(PivError):
    """A PIV file that is truncated, corrupt or inconsistent (names the file and line/field)."""

    def __init__(self, path: str | Path, message: str, *, line: int | None = None,
                 field: str | None = None) -> None:
        where = str(path)
        if line is not None:
            where += f", line {line}"
        if field is not None:
            where += f", field {field!r}"
        super().__init__(f"{where}: {message}")
        self.path, self.line, self.field = Path(path), line, field


class PivSeriesError(PivError):
    """A series that cannot be assembled: no files, or frames of different shapes."""


class PivDataError(PivError):
    """Readable data that cannot be used: an all-invalid frame, uncalibrated units, …"""


class PivConfigError(ConfigError, PivError):
    """A PIV plume-source setting that contradicts the data (e.g. a source outside the field)."""
