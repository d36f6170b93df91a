"""Bad input through the real command line: exit status 2, a clear message, no traceback, and
no output folder; and errors raised while the job runs (a component rejected when it is built,
a service lost mid-run), printed in the same style: ``oslkit: error: …``, the last line on
stderr, also in the run's ``oslkit.log``."""

from __future__ import annotations

import pickle
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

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
    assert _last_line(err).startswith("oslkit: error:") and "[ERROR]" not in out + err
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


# ----------------------------------------------------------------------------- while the job runs
#: the command line with one more plugin (argv[1]): ``refused`` registers a policy whose
#: constructor rejects its settings (a ConfigError at build, exit 2); ``lost`` a hook that fails
#: at the first step as a lost service would (a ServiceError, exit 3)
FAILING_RUN = """
import sys
from dataclasses import dataclass

from oslkit import hookimpl
from oslkit.app import run_hydra
from oslkit.errors import ServiceError
from oslkit.interfaces import Policy
from oslkit.plugins import make_plugin_manager


@dataclass
class RefusedConfig:
    pass


class RefusedPolicy(Policy):
    Config = RefusedConfig

    def __init__(self, config, context):
        raise ValueError("this policy refuses to be built")

    def decide(self, obs, encoded, retrieved):
        raise AssertionError("never built")


class Refused:
    @hookimpl
    def register_policies(self, register):
        register("refused", RefusedPolicy)


class Lost:
    @hookimpl
    def on_step_start(self, step, state, agent_ids):
        raise ServiceError("the test's service stopped answering")


pm = make_plugin_manager()
pm.register({"refused": Refused, "lost": Lost}[sys.argv[1]]())
sys.exit(run_hydra(sys.argv[2:], pm))
"""


def _last_line(err: str) -> str:
    lines = err.rstrip("\n").splitlines()
    return lines[-1] if lines else ""


def _failing_run(tmp_path: Path, env: dict[str, str], plugin: str,
                 *args: str) -> tuple[int, str, str]:
    """:data:`FAILING_RUN` with ``plugin`` and ``args`` (one short trial); (status, stdout,
    stderr)."""
    proc = subprocess.run([sys.executable, "-c", FAILING_RUN, plugin, *args, "episode.trials=1",
                           "output.progress=false"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, encoding="utf-8", timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize("plugin, args, status, message", [
    ("refused", ["policy=refused"], 2,
     "policy (policy 'refused'): this policy refuses to be built"),
    ("lost", [], 3, "the test's service stopped answering"),
])
def test_an_error_raised_while_the_job_runs_is_printed_alike(tmp_path, cli_environ, plugin, args,
                                                            status, message):
    run = tmp_path / "run"
    code, out, err = _failing_run(tmp_path, cli_environ, plugin, *args, f"hydra.run.dir={run}")
    assert code == status, f"exit {code}\nstdout:\n{out}\nstderr:\n{err}"
    assert "Traceback" not in out + err
    assert _last_line(err) == f"oslkit: error: {message}", err
    assert "[ERROR]" not in out + err  # once, not also as a timestamped log line
    assert re.search(rf"\[oslkit\]\[ERROR\] - {re.escape(message)}$",
                     (run / "oslkit.log").read_text(encoding="utf-8"), re.M)


def test_a_failed_sweep_job_says_where_its_outputs_are(tmp_path, cli_environ):
    sweep = tmp_path / "sweep"
    code, out, err = _failing_run(tmp_path, cli_environ, "lost", "--multirun", "seed=1,2",
                                  f"hydra.sweep.dir={sweep}")
    assert code == 3 and "Traceback" not in out + err, err
    assert _last_line(err) == (f"oslkit: error: the test's service stopped answering "
                               f"(outputs in {sweep / '0'})"), err


def test_a_job_failed_in_a_launchers_worker_reaches_the_launcher_as_its_last_line():
    """A launcher's worker sends its JobFailed back pickled: the launching process gets a
    SystemExit that Hydra lets through (no hint about HYDRA_FULL_ERROR after the line), with
    the error's exit status."""
    from oslkit.app import JobExit, JobFailed

    line = "oslkit: error: the LLM server stopped answering (outputs in multirun/x/0)"
    back = pickle.loads(pickle.dumps(JobFailed(line, 3)))
    assert isinstance(back, JobExit) and isinstance(back, SystemExit)
    assert (back.line, back.code) == (line, 3)
    again = pickle.loads(pickle.dumps(back))
    assert (again.line, again.code) == (line, 3)


@pytest.mark.slow  # a real sweep through joblib's worker processes: about 20 s
def test_a_failed_job_in_a_joblib_sweep_ends_with_its_line(tmp_path, cli_environ):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    sweep = tmp_path / "sweep"
    code, out, err = _failing_run(tmp_path, cli_environ, "refused", "--multirun",
                                  "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                                  "policy=refused", "seed=1,2", f"hydra.sweep.dir={sweep}")
    assert code == 2 and "Traceback" not in out + err, err
    assert re.fullmatch(r"oslkit: error: policy \(policy 'refused'\): this policy refuses to be "
                        rf"built \(outputs in {re.escape(str(sweep))}/[01]\)", _last_line(err)), err
    assert "HYDRA_FULL_ERROR" not in err
