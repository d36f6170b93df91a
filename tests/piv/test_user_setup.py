"""A user's first runs on measured PIV data (issue 21, parts 1 and 2): the shipped jet experiment
asks for its files instead of reading this repository's development data, a measured field
a few centimetres wide gets start ranges that fit it, and a success radius that reaches every
start is a startup error."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from oslkit.config import StartConfig
from oslkit.errors import ConfigError
from oslkit.session import check_success_radius, resolve_start
from oslkit.types import SearchArea

from _piv_testdata import data_path

REPO = Path(__file__).resolve().parents[2]
QUIET = ["output.plot=false", "output.progress=false"]


def _error_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if "error" in line.lower()]


def test_no_shipped_config_reads_the_development_data():
    """A shipped experiment must run for a user, who has no ../shared beside the checkout."""
    shipped = [*REPO.joinpath("oslkit").rglob("*.yaml"), *REPO.joinpath("conf").rglob("*.yaml"),
               *REPO.joinpath("plugins").rglob("*.yaml")]
    assert shipped
    def reads_it(path: Path) -> bool:  # a value, not a comment saying where data came from
        return any("shared/data" in line.split("#", 1)[0]
                   for line in path.read_text(encoding="utf-8").splitlines())

    offending = [str(p.relative_to(REPO)) for p in shipped if reads_it(p)]
    assert not offending, f"shipped configs that read ../shared/data: {offending}"


def test_jet_moth_without_its_files_names_the_setting_and_where_they_come_from(run_cli):
    code, out, err = run_cli("+experiment=jet_moth", *QUIET)
    assert code == 2, out + err
    assert "Traceback" not in out + err
    errors = _error_lines(out + err)
    assert len(errors) == 1, out + err
    assert "plume_source.path" in errors[0] and "pivpy" in errors[0], errors[0]


def test_jet_moth_with_a_wrong_folder_says_where_the_files_come_from(run_cli, tmp_path):
    code, out, err = run_cli("+experiment=jet_moth", f"plume_source.path={tmp_path / 'nope'}",
                             *QUIET)
    assert code == 2, out + err
    errors = _error_lines(out + err)
    assert len(errors) == 1 and "no such file or folder" in errors[0], out + err
    assert "pivpy" in errors[0]


def test_jet_moth_runs_from_any_folder_given_its_files(run_cli, tmp_path):
    jet = data_path("pivmat_jet")
    elsewhere = tmp_path / "somewhere" / "else"
    elsewhere.mkdir(parents=True)
    code, out, err = run_cli("+experiment=jet_moth", f"plume_source.path={jet}",
                             "episode.trials=2", f"hydra.run.dir={tmp_path / 'run'}", *QUIET,
                             cwd=elsewhere)
    assert code == 0, out + err
    assert (tmp_path / "run" / "trials.csv").exists()


def test_docs_piv_example_runs_as_written(run_cli, tmp_path):
    """docs/piv.md's run on the Insight frames, copied to runs/ as the example has them."""
    runs = tmp_path / "runs"
    runs.mkdir()
    for f in data_path("insight").glob("Run*.vec"):
        shutil.copy(f, runs / f.name)
    doc = (REPO / "docs" / "piv.md").read_text(encoding="utf-8")
    block = doc[doc.index("python -m oslkit plume_source=piv"):]
    command = block[:block.index("# a run on measured frames")].replace("\\\n", " ")
    args = shlex.split(command)[3:]  # as the shell splits it, after "python -m oslkit"
    code, out, err = run_cli(*args, "episode.trials=4", f"hydra.run.dir={tmp_path / 'run'}",
                             *QUIET)
    assert code == 0, out + err
    assert "the default start ranges" in out + err and "do not fit this map" in out + err


# ---------------------------------------------------------------------------- the rules
TUNNEL = SearchArea(0, 200, -110, 110, 2, 12, 0.01)
FILM = SearchArea(0.03, 1.97, -1.97, -0.03, 1.2, -1.0, 0.01)


def test_default_ranges_that_fit_are_kept_exactly():
    start = StartConfig()
    assert resolve_start(start, TUNNEL) == (start, None)


def test_ranges_the_user_set_are_never_replaced():
    start = StartConfig(x_range=[100.0, 150.0])
    assert resolve_start(start, FILM) == (start, None)  # check_start_positions says what is wrong


def test_default_ranges_that_do_not_fit_come_from_the_map():
    chosen, why = resolve_start(StartConfig(), FILM)
    assert why and "do not fit this map" in why and "episode.start.x_range" in why
    corners = [[chosen.x_range[0], chosen.y_range[0]], [chosen.x_range[1], chosen.y_range[1]]]
    assert FILM.contains(np.array(corners)).all()
    # the source sits at x = 1.2, past the middle: the robots start on the low-x half
    assert chosen.x_range[1] <= 1.0 + 1e-9
    assert chosen.y_range[1] - chosen.y_range[0] == pytest.approx(0.75 * 1.94)


def test_a_success_radius_that_reaches_every_start_is_an_error():
    with pytest.raises(ConfigError, match="episode.success_radius_m=0.1 reaches every start"):
        check_success_radius(StartConfig(x_range=[0.5, 1.5], y_range=[-1.5, -0.5]), FILM, 0.1)
    check_success_radius(StartConfig(x_range=[0.5, 1.5], y_range=[-1.5, -0.5]), FILM, 0.001)
    check_success_radius(StartConfig(), TUNNEL, 0.1)
