"""Bad input: each case gives a clear OslkitError naming the file (and line or field), from the
library and through the command line (non-zero exit, the message, no traceback)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from oslkit.app import main as oslkit_main
from oslkit.errors import OslkitError
from oslkit_plugins.piv import (PivConfigError, PivDataError, PivFileError, PivFormatError,
                                PivSeriesError, read_series)

from _piv_testdata import data_path, write_openpiv


def _insight_lines():
    path = sorted(data_path("insight").glob("*.vec"))[0]
    return path.read_text().splitlines(keepends=True)


# ----------------------------------------------------------------------------- the cases
def truncated_insight(tmp: Path) -> Path:
    p = tmp / "Run000001.vec"
    p.write_text("".join(_insight_lines()[:2001]))
    return p


def cut_mid_row_insight(tmp: Path) -> Path:
    p = tmp / "cut.vec"
    p.write_text("".join(_insight_lines()[:101]) + "0.312480, -10.0")
    return p


def corrupt_row_insight(tmp: Path) -> Path:
    lines = _insight_lines()
    lines[57] = "0.312480, -5.000000, abc, 0.1, 1\n"
    p = tmp / "corrupt.vec"
    p.write_text("".join(lines))
    return p


def truncated_vc7(tmp: Path) -> Path:
    p = tmp / "B00001.vc7"
    p.write_bytes(data_path("pivmat_jet", "B00001.VC7").read_bytes()[:20000])
    return p


def truncated_pivlab(tmp: Path) -> Path:
    p = tmp / "session.mat"
    p.write_bytes(data_path("pivlab", "test_pivlab.mat").read_bytes()[:3000])
    return p


def corrupt_npz(tmp: Path) -> Path:
    p = tmp / "frames.npz"
    np.savez(p, x=np.arange(3.0), y=np.arange(2.0), u=np.zeros((2, 3)), v=np.zeros((2, 3)))
    p.write_bytes(p.read_bytes()[:-200])
    return p


def unsupported(tmp: Path) -> Path:
    p = tmp / "field.vec"  # a PIV suffix, but not PIV content
    p.write_text("This is a lab notebook, not a vector field.\nu and v were measured.\n")
    return p


def mixed_shapes(tmp: Path) -> Path:
    write_openpiv(tmp / "f1.txt", np.ones((3, 4)), np.zeros((3, 4)))
    write_openpiv(tmp / "f2.txt", np.ones((3, 5)), np.zeros((3, 5)))
    return tmp / "f*.txt"


def all_invalid(tmp: Path) -> Path:
    write_openpiv(tmp / "f1.txt", np.ones((3, 4)), np.zeros((3, 4)), np.zeros((3, 4)))
    write_openpiv(tmp / "f2.txt", np.ones((3, 4)), np.zeros((3, 4)), np.ones((3, 4)))
    return tmp


def empty_folder(tmp: Path) -> Path:
    p = tmp / "empty"
    p.mkdir()
    return p


LOADER_CASES = [
    # (make, error class, text the message must hold; {file} is the offending file)
    (truncated_insight, PivFileError, ["{file}", "line 2001", "ZONE I=63, J=63", "truncated"]),
    (cut_mid_row_insight, PivFileError, ["{file}", "line 102", "expected 5 numbers, found 2"]),
    (corrupt_row_insight, PivFileError, ["{file}", "line 58", "'abc' is not a number"]),
    (truncated_vc7, PivFileError, ["{file}", "DaVis", "corrupt"]),
    (truncated_pivlab, PivFileError, ["{file}", "truncated"]),
    (corrupt_npz, PivFileError, ["{file}", ".npz", "corrupt"]),
    (unsupported, PivFormatError, ["{file}", "unsupported format", "insight", "davis_vc7",
                                   "openpiv", "pivlab", "npz", "netcdf"]),
    (mixed_shapes, PivSeriesError, ["f2.txt", "3 × 5", "f1.txt", "3 × 4"]),
    (all_invalid, PivDataError, ["f2.txt", "every vector", "invalid"]),
    (empty_folder, PivSeriesError, ["{file}", "empty"]),
]


def _expect(text: str, parts: list[str], target: Path) -> None:
    for part in parts:
        assert part.replace("{file}", str(target)) in text, (part, text)


@pytest.mark.parametrize("make, error, parts", LOADER_CASES, ids=[c[0].__name__ for c in LOADER_CASES])
def test_loader_errors(tmp_path, make, error, parts):
    target = make(tmp_path)
    with pytest.raises(error) as info:
        read_series(target)
    assert isinstance(info.value, OslkitError)
    _expect(str(info.value), parts, target)


def test_skip_invalid_frames_drops_the_empty_frame(tmp_path, caplog):
    from oslkit_plugins.piv import LoadOptions

    series = read_series(all_invalid(tmp_path), LoadOptions(skip_invalid_frames=True))
    assert [p.name for p in series.files] == ["f1.txt"]
    assert "f2.txt" in caplog.text and "no valid vector" in caplog.text


def test_glob_without_matches(tmp_path):
    with pytest.raises(PivSeriesError, match="no files match"):
        read_series(tmp_path / "Run*.vec")


# ----------------------------------------------------------------------------- the CLI
def _cli(capsys, *overrides: str) -> tuple[int, str]:
    rc = oslkit_main(["plume_source=piv", *overrides, "output.progress=false",
                      "episode.trials=2"])
    captured = capsys.readouterr()
    return rc, captured.out + captured.err


@pytest.mark.parametrize("make, error, parts", LOADER_CASES, ids=[c[0].__name__ for c in LOADER_CASES])
def test_cli_reports_bad_files_without_traceback(tmp_path, capsys, make, error, parts):
    target = make(tmp_path)
    rc, out = _cli(capsys, f"plume_source.path={target}", f"cache_dir={tmp_path / 'cache'}",
                   "plume_source.source_x=0", "plume_source.source_y=0")
    assert rc == 2
    assert "Traceback" not in out and "oslkit: error:" in out
    _expect(out, parts, target)


def test_source_outside_the_measured_area(tmp_path, capsys):
    folder = data_path("insight")
    # the soap film spans x 0.03…1.97, y −1.97…−0.03 cm
    rc, out = _cli(capsys, f"plume_source.path={folder}", f"cache_dir={tmp_path}",
                   "plume_source.source_x=5", "plume_source.source_y=-1")
    assert rc == 2 and "Traceback" not in out
    assert "source (5, -1) lies outside the measured area" in out and str(folder) in out
    from oslkit import compose
    with pytest.raises(PivConfigError, match="outside the measured area"):
        compose(["plume_source=piv", f"plume_source.path={folder}", f"cache_dir={tmp_path}",
                 "plume_source.source_x=0.5", "plume_source.source_y=3"])


def test_missing_path_and_uncalibrated_data(tmp_path, capsys):
    rc, out = _cli(capsys, f"cache_dir={tmp_path}")
    assert rc == 2 and "plume_source.path is not set" in out
    path = data_path("openpiv", "exp1_001_b.txt")
    rc, out = _cli(capsys, f"plume_source.path={path}", f"cache_dir={tmp_path}",
                   "plume_source.source_x=100", "plume_source.source_y=100")
    assert rc == 2 and "px" in out and "plume_source.pixel_size_mm" in out


def test_bad_config_values_name_the_field(capsys, tmp_path):
    rc, out = _cli(capsys, "plume_source.path=x", "plume_source.x_min=3")
    assert rc == 2 and "x_min and x_max" in out
    rc, out = _cli(capsys, "plume_source.path=x", "plume_source.davis_choice=7")
    assert rc == 2 and "davis_choice" in out
    rc, out = _cli(capsys, "plume_source.path=x", "plume_source.resample=cubic")
    assert rc == 2 and "resample" in out


def test_real_process_exits_non_zero_with_the_message(tmp_path):
    """One true subprocess: the message on stderr, status 2, no traceback anywhere."""
    target = truncated_insight(tmp_path)
    env = {**os.environ, "OSLKIT_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-m", "oslkit", "plume_source=piv",
                           f"plume_source.path={target}", "output.progress=false"],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr + proc.stdout
    assert f"{target}, line 2001" in proc.stderr
