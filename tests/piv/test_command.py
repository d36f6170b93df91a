"""``python -m oslkit piv info|convert``."""

from __future__ import annotations

import re

import numpy as np
import pytest

from oslkit.cli import run_command
from oslkit_plugins.piv import read_series

from _piv_testdata import data_path


def test_convert_writes_the_npz_layout_and_prints_a_summary(tmp_path, capsys):
    folder = data_path("insight")
    out = tmp_path / "soap.npz"
    assert run_command("piv", ["convert", str(folder / "Run*.vec"), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    src = read_series(folder)
    assert f"wrote {out}" in text
    assert "shape:          5 × 63 × 63 (T × ny × nx)" in text
    assert re.search(r"dx = 0\.00031248 m", text)
    assert f"valid fraction: {src.valid_fraction:.4f}" in text
    speed = src.frames.speed()[src.frames.valid]
    assert f"p50 {np.percentile(speed, 50):.4g}" in text and f"p99 {np.percentile(speed, 99):.4g}" in text
    with np.load(out) as z:
        assert z["u"].shape == (5, 63, 63) and str(z["length_unit"]) == "m"
        assert str(z["velocity_unit"]) == "m/s"
        np.testing.assert_array_equal(z["valid"], src.frames.valid)


def test_convert_to_netcdf_and_info(tmp_path, capsys):
    out = tmp_path / "jet.nc"
    vc7 = data_path("pivmat_jet", "B00001.VC7")
    assert run_command("piv", ["convert", str(vc7), "-o", str(out)]) == 0
    capsys.readouterr()
    assert run_command("piv", ["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "format:         netcdf" in text and "1 × 128 × 128" in text


def test_convert_with_calibration_flags(tmp_path, capsys):
    path = data_path("openpiv", "exp1_001_b.txt")
    assert run_command("piv", ["info", str(path), "--pixel-size-mm", "0.1",
                               "--time-step-s", "0.01"]) == 0
    text = capsys.readouterr().out
    assert "lengths m, velocities m/s" in text and "dx = 0.0016 m" in text


def test_command_errors(tmp_path, capsys):
    assert run_command("piv", ["info", str(tmp_path)]) == 2
    assert "is empty" in capsys.readouterr().err
    path = data_path("openpiv", "exp1_001_b.txt")
    assert run_command("piv", ["convert", str(path), "-o", str(tmp_path / "x.csv")]) == 2
    assert ".npz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        run_command("piv", ["convert", str(path)])  # argparse: -o is required
