"""The MQ-3 calibration file: what ``hardware calibrate-mq3`` writes and ``mq3_serial`` reads.

A small YAML file::

    # MQ-3 calibration, written by `python -m oslkit hardware calibrate-mq3`
    baseline_counts: 102.4        # mean reading in clean air
    baseline_std_counts: 1.3      # its standard deviation (the noise)
    gain_counts_per_ppm: 0.85     # counts above the baseline per ppm of the reference; null: none
    reference_ppm: 200.0
    reference_counts: 272.4
    samples: {clean_air: 300, reference: 300}
    port: /dev/oslkit-mq3
    written: '2025-01-01T12:00:00+00:00'

The gain is a one-point linear calibration around the reference: an MQ-3's resistance
follows a power law in concentration (datasheet Rs/R0 curve), so it holds near the reference's
concentration, not across decades.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional

import yaml

from oslkit.errors import ConfigError
from oslkit.recording import atomic_write_text

__all__ = ["MQ3Calibration", "read_calibration", "write_calibration"]


@dataclass
class MQ3Calibration:
    """A calibration: the clean-air baseline and, against a reference, the gain."""

    baseline_counts: float
    baseline_std_counts: float = 0.0
    gain_counts_per_ppm: Optional[float] = None
    reference_ppm: Optional[float] = None
    reference_counts: Optional[float] = None
    samples: dict = field(default_factory=dict)
    port: str = ""
    written: str = ""


def write_calibration(path: Path, cal: MQ3Calibration) -> None:
    """Write ``cal`` to ``path`` atomically: a reader sees the old file or the new one, never a
    half-written one (a temporary file in the same folder, renamed over it)."""
    path = Path(path)
    text = ("# MQ-3 calibration, written by `python -m oslkit hardware calibrate-mq3`; read by\n"
            "# sensor@sensors.chemical=mq3_serial sensors.chemical.calibration=<this file>\n"
            + yaml.safe_dump(asdict(cal), sort_keys=False))
    try:
        atomic_write_text(path, text)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the calibration ({exc.strerror or exc})") from None


def read_calibration(path: Path | str) -> MQ3Calibration:
    """The calibration in ``path``; a missing or invalid file is one sentence (ConfigError)."""
    path = Path(path).expanduser()
    try:
        data: Any = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"MQ-3 calibration file {path} does not exist; write one with "
                          f"`python -m oslkit hardware calibrate-mq3 --port … --out {path}`"
                          ) from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"MQ-3 calibration file {path} cannot be read "
                          f"({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict) or "baseline_counts" not in data:
        raise ConfigError(f"MQ-3 calibration file {path} has no baseline_counts; it must be a "
                          f"file written by `python -m oslkit hardware calibrate-mq3`")
    known = set(MQ3Calibration.__dataclass_fields__)
    cal = MQ3Calibration(**{k: v for k, v in data.items() if k in known})
    gain = cal.gain_counts_per_ppm
    if not (isinstance(cal.baseline_counts, (int, float)) and math.isfinite(cal.baseline_counts)
            and cal.baseline_counts >= 0):
        raise ConfigError(f"MQ-3 calibration file {path}: baseline_counts must be a number ≥ 0; "
                          f"got {cal.baseline_counts!r}")
    if gain is not None and not (isinstance(gain, (int, float)) and gain > 0):
        raise ConfigError(f"MQ-3 calibration file {path}: gain_counts_per_ppm must be > 0 or "
                          f"null; got {gain!r}")
    return cal
