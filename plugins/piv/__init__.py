"""Measured PIV data: loaders for the PIV software formats, a ``piv`` plume source that replays
the frames, and the ``python -m oslkit piv`` command (``info``, ``convert``).

Loading::

    from oslkit_plugins.piv import read_frames, read_series
    frames = read_frames("data/pivmat_jet")                  # VectorFrames, lengths in m
    series = read_series("runs/Run*.vec")                    # + scalar fields, files, metadata

Formats (detected from the content): TSI Insight ``.vec``, LaVision DaVis ``.vc7`` and text
export, OpenPIV ``.txt``/``.vec``, PIVlab ``.mat``, and oslkit's ``.npz`` and netCDF layouts.
See ``docs/piv.md``.
"""

from __future__ import annotations

from oslkit import hookimpl

from .detect import SUPPORTED, PivFormat, detect_format
from .errors import (PivConfigError, PivDataError, PivError, PivFileError, PivFormatError,
                     PivSeriesError)
from .layouts import read_netcdf, read_npz, write_netcdf, write_npz
from .plume import PivConfig, PivPlumeSource
from .resample import Resample, resample_frames
from .series import LoadOptions, PivSeries, expand_inputs, read_file, read_frames, read_series
from .units import Calibration

__all__ = [
    "Calibration", "LoadOptions", "PivConfig", "PivConfigError", "PivDataError", "PivError",
    "PivFileError", "PivFormat", "PivFormatError", "PivPlumeSource", "PivSeries",
    "PivSeriesError", "Resample", "SUPPORTED", "detect_format", "expand_inputs", "read_file",
    "read_frames", "read_netcdf", "read_npz", "read_series", "resample_frames", "write_netcdf",
    "write_npz",
]


@hookimpl
def register_plume_sources(register):
    register("piv", PivPlumeSource)


def _piv_command(argv: list[str]) -> int:
    from .cli import main

    return main(argv)


@hookimpl
def register_commands(register):
    register("piv", _piv_command, "inspect measured PIV files and convert them to the .npz layout")
