"""Bad input through the real command line: exit status 2, a clear message, no traceback, and
no output folder."""

from __future__ import annotations

import re
from importlib import resources

import pytest

from oslkit_plugins.windtunnel import WindTunnelConfig
from oslkit.types import SearchArea


def _map() -> str:
    c = WindTunnelConfig()
    return SearchArea(c.x_min, c.x_max, c.y_min, c.y_max, c.source_x, c.source_y,
                      c.unit_m).describe()


def _experiments() -> list[str]:
    folder = resources.files("oslkit.conf") / "experiment"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


# (overrides, patterns the error message must match)
CASES = {
    "unknown-plugin": (["policy=mothh"], [r"'mothh'", r"\bmoth\b"]),
    "misspelt-key": (["policy.treshold=1"],
                     [r"policy\.treshold", r"Did you mean 'policy\.threshold'",
                      r"cast_side", r"sweep_steps", r"threshold"]),
    "negative-speed": (["motion.speed_mps=-1"], [r"motion\.speed_mps", r"> 0", r"-1"]),
    "string-threshold": (["policy.threshold=high"],
                         [r"policy\.threshold", r"'high'", r"(?i)float"]),
    "start-off-map": (["episode.start.mode=fixed", "episode.start.positions=[[500,0]]"],
                      [r"episode\.start\.positions", r"500", r"outside", re.escape(_map())]),
    "zero-success-radius": (["episode.success_radius_m=0"],
                            [r"episode\.success_radius_m", r"> 0"]),
    "unknown-experiment": (["+experiment=nope"],
                           [r"'nope'", *[rf"\b{re.escape(e)}\b" for e in _experiments()]]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_reported_clearly(run_cli, tmp_path, case):
    overrides, patterns = CASES[case]
    status, out, err = run_cli(*overrides)
    assert status == 2, f"exit status {status}\nstdout:\n{out}\nstderr:\n{err}"
    assert "Traceback" not in out + err
    for pattern in patterns:
        assert re.search(pattern, err), f"stderr does not match {pattern!r}:\n{err}"
    assert err.startswith("oslkit: error:")
    assert not (tmp_path / "outputs").exists() and not (tmp_path / "multirun").exists()


def test_bad_sweep_point_is_reported_before_any_job(run_cli, tmp_path):
    status, out, err = run_cli("--multirun", "policy=mothh,moth", "episode.trials=2")
    assert status == 2 and "Traceback" not in out + err
    assert re.search(r"'mothh'", err)
    assert not (tmp_path / "multirun").exists()


def test_unknown_top_level_key(run_cli, tmp_path):
    status, out, err = run_cli("episod.trials=3")
    assert status == 2 and "Traceback" not in out + err
    assert "episod" in err and "episode" in err
    assert not (tmp_path / "outputs").exists()


@pytest.mark.parametrize("sweep, pattern", [
    (["policy=moth,mothh"], r"there is no policy named 'mothh'"),
    (["policy.threshold=1,high"], r"policy\.threshold.*'high'"),
    (["motion.speed_mps=0.04,-1", "policy.threshold=1,2"], r"motion\.speed_mps must be > 0"),
])
def test_bad_value_later_in_a_sweep_is_reported_before_any_job(run_cli, tmp_path, sweep, pattern):
    status, out, err = run_cli("--multirun", *sweep, "episode.trials=2")
    assert status == 2, f"exit status {status}\nstderr:\n{err}"
    assert "Traceback" not in out + err
    assert re.search(pattern, err), err
    assert "in the sweep job with:" in err
    assert not (tmp_path / "multirun").exists()


def test_config_dir_runs_are_prevalidated_too(run_cli, tmp_path):
    extra = tmp_path / "myconf" / "experiment"
    extra.mkdir(parents=True)
    (extra / "mine.yaml").write_text("# @package _global_\nexperiment: mine\nepisode:\n  trials: 2\n")
    status, out, err = run_cli("-cd", str(tmp_path / "myconf"), "+experiment=mine", "policy.treshold=3")
    assert status == 2 and "Did you mean 'policy.threshold'" in err, err
    status, out, err = run_cli("-cd", str(tmp_path / "myconf"), "+experiment=mine", "output.plot=false")
    assert status == 0, err
    assert "| mine | 2 |" in out + err


def test_help_lists_the_commands_then_hydras_groups(run_cli):
    """``--help`` names every subcommand (built-in and the plugins'), which Hydra's own help
    cannot, and then shows Hydra's config groups as before; it starts no run."""
    code, out, err = run_cli("--help", cache=False)
    assert code == 0, err
    commands, _, hydra_help = out.partition("== Configuration groups ==")
    assert hydra_help, out
    for name in ("reproduce", "report", "plugins", "memory", "hardware"):
        assert re.search(rf"^  python -m oslkit {name}\s+\S", commands, re.M), (name, commands)
    assert re.search(r"^row: t2_flipped_0shot", hydra_help, re.M)
