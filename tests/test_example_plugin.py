"""The third-party example plugin (examples/oslkit-example), installed for real.

pip installs the example distribution into a temporary folder once per module; every check then
runs oslkit in a subprocess with that folder on PYTHONPATH, so oslkit finds the plugin exactly as
it would find a stranger's: through its entry points, with no change to oslkit. A few unit
checks import the installed copy directly. ``cache_dir`` is the session-wide test cache
(tests/conftest.py).
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from oslkit import hookimpl
from testenv import pip_install_offline

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "oslkit-example"
TIMEOUT_S = 180

# A short, quiet run: no plot, no progress bar.
QUIET = ["output.plot=false", "output.progress=false"]


def _tail(text: str, n: int = 3000) -> str:
    return text[-n:] if len(text) > n else text


def _pip_install(source: Path, target: Path, cwd: Path) -> None:
    """pip-install the distribution in ``source`` into the folder ``target`` (see
    :func:`testenv.pip_install_offline`)."""
    pip_install_offline([source], target, cwd)


def _already_installed() -> Path | None:
    """The folder holding the ``oslkit_example`` package where the example is installed in the
    test environment itself (a contributor's ``pip install -e examples/oslkit-example``), else
    None. A second copy in a target folder would then register every plugin name twice."""
    import importlib.metadata as md
    import importlib.util

    try:
        md.distribution("oslkit-example")
    except md.PackageNotFoundError:
        return None
    spec = importlib.util.find_spec("oslkit_example")
    if spec is None or spec.origin is None:
        return None
    return Path(spec.origin).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example as installed: where the test environment has it installed already (e.g.
    editable), that install; else installed with pip into a temporary target folder (built
    from a copy, so the build's egg-info and build/ folders never land in the repository)."""
    present = _already_installed()
    if present is not None:
        return present
    base = tmp_path_factory.mktemp("example_plugin")
    source = base / "src"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns(
        "build", "*.egg-info", "__pycache__"))
    target = base / "site"
    _pip_install(source, target, base)
    assert (target / "oslkit_example" / "__init__.py").exists(), "pip installed no package"
    return target


def _env(target: Path, cache_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target)] + (
        [env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    # check_registered builds the default plume too: keep its frames in the test cache
    env.update(OSLKIT_CACHE_DIR=str(cache_dir), PYTHONIOENCODING="utf-8", NO_COLOR="1")
    env.pop("HYDRA_FULL_ERROR", None)
    return env


def _python(args: list[str], target: Path, cache_dir: Path, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          encoding="utf-8", timeout=TIMEOUT_S, cwd=cwd,
                          env=_env(target, cache_dir))


def _oslkit(args: list[str], target: Path, cache_dir: Path, cwd: Path) -> subprocess.CompletedProcess:
    return _python(["-m", "oslkit", *args], target, cache_dir, cwd)


def _ok(proc: subprocess.CompletedProcess, what: str) -> None:
    assert proc.returncode == 0, (f"{what} exited {proc.returncode}\n--- stdout ---\n"
                                  f"{_tail(proc.stdout)}\n--- stderr ---\n{_tail(proc.stderr)}")


def _rows(path: Path) -> list[dict[str, str]]:
    held = sorted(p.name for p in path.parent.iterdir()) if path.parent.is_dir() else "nothing"
    assert path.exists(), f"{path.name} was not written ({path.parent} holds {held})"
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# ------------------------------------------------------------------------- through the CLI
def test_plugins_command_lists_the_example(installed: Path, cache_dir: Path, tmp_path: Path) -> None:
    proc = _oslkit(["plugins"], installed, cache_dir, tmp_path)
    _ok(proc, "python -m oslkit plugins")
    rows = {line.split()[0]: line for line in proc.stdout.splitlines() if line.strip()}
    assert "oslkit_example" in rows, f"the example plugin is not listed:\n{proc.stdout}"
    main = rows["oslkit_example"]
    assert "oslkit-example 0.1.0" in main, f"distribution and version missing: {main!r}"
    for provided in ("plume_source: gaussian", "policy: zigzag", "sensor: noisy_chemical"):
        assert provided in main, f"{provided!r} missing from {main!r}"
    fence = rows.get("oslkit_example_geofence", "")
    assert "oslkit-example 0.1.0" in fence and "sensor: geofence" in fence, (
        f"the geofence plugin is not listed as expected:\n{proc.stdout}")


def test_plugins_command_shows_the_geofences_run_time_hooks(installed: Path, cache_dir: Path,
                                                          tmp_path: Path) -> None:
    proc = _oslkit(["plugins"], installed, cache_dir, tmp_path)
    _ok(proc, "python -m oslkit plugins")
    fence = next(ln for ln in proc.stdout.splitlines()
                 if ln.startswith("oslkit_example_geofence "))
    assert "in every run: on_run_start, on_run_end, override_command (veto)" in fence, fence
    hooks = proc.stdout.split("Hooks each plugin implements", 1)[1]
    line = next(ln for ln in hooks.splitlines() if ln.split()[:1] == ["oslkit_example_geofence:"])
    assert line.split(None, 1)[1] == ("registration: register_sensors; observer: on_run_start, "
                                      "on_run_end; veto: override_command"), line
    assert "In every run: oslkit_example_geofence" in hooks, hooks


# ------------------------------------------------------------- a plugin that only implements hooks
#: A third party's e-stop, as its own distribution: no component, no config folder, only an
#: observer and a veto hook. It halts every robot in every run, whatever the config selects.
_ESTOP_PYPROJECT = """\
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "oslkit-test-estop"
version = "0.3.1"
dependencies = ["oslkit"]

[project.entry-points.oslkit]
test_estop = "oslkit_test_estop"

[tool.setuptools]
packages = ["oslkit_test_estop"]
"""
_ESTOP_MODULE = """\
import logging

import numpy as np

from oslkit import hookimpl
from oslkit.types import Command

log = logging.getLogger("oslkit_test_estop")


@hookimpl
def on_run_start(run):
    log.warning("e-stop armed: every command is replaced by a stop")


@hookimpl
def override_command(observation, command):
    return Command(heading_rad=command.heading_rad, speed_mps=np.zeros_like(command.speed_mps))
"""


@pytest.fixture(scope="module")
def estop(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hooks-only e-stop distribution pip-installed into a temporary target folder."""
    base = tmp_path_factory.mktemp("estop_plugin")
    source = base / "src"
    (source / "oslkit_test_estop").mkdir(parents=True)
    (source / "pyproject.toml").write_text(_ESTOP_PYPROJECT, encoding="utf-8")
    (source / "oslkit_test_estop" / "__init__.py").write_text(_ESTOP_MODULE, encoding="utf-8")
    target = base / "site"
    _pip_install(source, target, base)
    assert any(target.glob("oslkit_test_estop-0.3.1.dist-info")), sorted(target.iterdir())
    return target


def _in_every_run(listing: str) -> list[str]:
    """The plugins the listing says act in every run (other installed plugins may too: the
    example's geofence, where the example is installed in the test environment itself)."""
    for line in listing.splitlines():
        if line.strip().startswith("In every run:"):
            return [name.strip() for name in line.split(":", 1)[1].split(",")]
    return []


def test_a_hooks_only_plugin_is_listed_with_its_hooks(estop: Path, cache_dir: Path,
                                                       tmp_path: Path) -> None:
    proc = _oslkit(["plugins"], estop, cache_dir, tmp_path)
    _ok(proc, "python -m oslkit plugins")
    row = next((ln for ln in proc.stdout.splitlines() if ln.startswith("test_estop ")), None)
    assert row is not None, f"the hooks-only plugin is not listed:\n{proc.stdout}"
    assert row.split()[1:3] == ["oslkit-test-estop", "0.3.1"], row
    assert row.rstrip().endswith("in every run: on_run_start, override_command (veto)"), row
    hooks = proc.stdout.split("Hooks each plugin implements", 1)[1]
    line = next(ln for ln in hooks.splitlines() if ln.split()[:1] == ["test_estop:"])
    assert line.split(None, 1)[1] == "observer: on_run_start; veto: override_command", line
    assert "test_estop" in _in_every_run(hooks), hooks
    # disabled, it is listed as such and with no hooks
    env = {**_env(estop, cache_dir), "OSLKIT_DISABLE_PLUGINS": "test_estop"}
    proc = subprocess.run([sys.executable, "-m", "oslkit", "plugins"], capture_output=True,
                          text=True, encoding="utf-8", timeout=TIMEOUT_S, cwd=tmp_path, env=env)
    _ok(proc, "python -m oslkit plugins with the e-stop disabled")
    rows = [ln for ln in proc.stdout.splitlines() if "test_estop" in ln]
    assert len(rows) == 1 and rows[0].rstrip().endswith("disabled (OSLKIT_DISABLE_PLUGINS)"), rows
    assert "test_estop" not in _in_every_run(proc.stdout)


def test_a_hooks_only_plugin_acts_in_every_run(estop: Path, cache_dir: Path,
                                               tmp_path: Path) -> None:
    """What the listing warns of: with nothing in the config naming it, the e-stop halts a
    moth run's robots (they time out where they started)."""
    run_dir = tmp_path / "run"
    proc = _oslkit(["+experiment=original_moth", "episode.trials=2", "episode.time_limit_s=5",
                    f"cache_dir={cache_dir}", f"hydra.run.dir={run_dir}", *QUIET],
                   estop, cache_dir, tmp_path)
    _ok(proc, "a moth run with the e-stop installed")
    assert "e-stop armed" in proc.stdout + proc.stderr
    trials = _rows(run_dir / "trials.csv")
    assert [r["outcome"] for r in trials] == ["timeout", "timeout"], trials
    assert all(float(r["distance_m"]) == 0.0 for r in trials), trials


def test_experiment_with_the_example_components(installed: Path, cache_dir: Path,
                                                tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = _oslkit(["policy=zigzag", "plume_source=gaussian", "episode.trials=5",
                    "episode.start.x_range=[150,250]", "episode.start.y_range=[-20,20]",
                    f"cache_dir={cache_dir}", f"hydra.run.dir={run_dir}", *QUIET],
                   installed, cache_dir, tmp_path)
    _ok(proc, "the zigzag/gaussian experiment")
    trials = _rows(run_dir / "trials.csv")
    assert len(trials) == 5, f"expected 5 trials, got {len(trials)}: {trials}"
    successes = sum(int(r["success"]) for r in trials)
    assert successes >= 1, f"no zigzag trial found the Gaussian source: {trials}"
    config = (run_dir / "config.yaml").read_text(encoding="utf-8")
    assert "name: gaussian" in config and "name: zigzag" in config, config


def test_plugins_command_shows_the_config_folder(installed: Path, cache_dir: Path,
                                                 tmp_path: Path) -> None:
    proc = _oslkit(["plugins"], installed, cache_dir, tmp_path)
    _ok(proc, "python -m oslkit plugins")
    main = next(ln for ln in proc.stdout.splitlines() if ln.startswith("oslkit_example "))
    for provided in ("config: experiment/gaussian_zigzag", "config: policy/zigzag_wide"):
        assert provided in main, f"{provided!r} missing from {main!r}"
    section = proc.stdout.split("Config folders", 1)[-1].splitlines()
    folders = [ln.split() for ln in section if ln.strip()[:1].isdigit()]
    # oslkit's own folder first, then the plugins' by plugin name (other installed plugins with
    # a config folder of their own sort among them)
    assert folders[0][1] == "pkg://oslkit.conf", (
        f"oslkit's own folder should come first:\n{proc.stdout}")
    plugins = [f[3] for f in folders[1:]]  # "2. pkg://… plugin <name> <location>"
    assert plugins == sorted(plugins) and "oslkit_example" in plugins, (
        f"the plugins' folders should follow, by plugin name:\n{proc.stdout}")
    example = folders[1 + plugins.index("oslkit_example")]
    assert example[1] == "pkg://oslkit_example.conf", example
    location = Path(example[-1])
    assert location == installed / "oslkit_example" / "conf", (
        f"the example's folder should be the installed package data, not {location}")
    assert (location / "experiment" / "gaussian_zigzag.yaml").is_file()
    assert "experiment: gaussian_zigzag" in proc.stdout and "policy: zigzag_wide" in proc.stdout


def test_packaged_experiment_runs_without_config_dir(installed: Path, cache_dir: Path,
                                                     tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = _oslkit(["+experiment=gaussian_zigzag", "episode.trials=3", f"cache_dir={cache_dir}",
                    f"hydra.run.dir={run_dir}", *QUIET], installed, cache_dir, tmp_path)
    _ok(proc, "+experiment=gaussian_zigzag after pip install")
    assert len(_rows(run_dir / "trials.csv")) == 3
    config = (run_dir / "config.yaml").read_text(encoding="utf-8")
    assert "experiment: gaussian_zigzag" in config and "name: geofence" in config, config
    overrides = (run_dir / ".hydra" / "overrides.yaml").read_text(encoding="utf-8")
    assert "searchpath" not in overrides, f"the search path is not a task override:\n{overrides}"


def test_config_dir_extends_the_plugins_experiment(installed: Path, cache_dir: Path,
                                                   tmp_path: Path) -> None:
    mine = tmp_path / "mine" / "experiment"
    mine.mkdir(parents=True)
    (mine / "mine.yaml").write_text("# @package _global_\ndefaults:\n  - gaussian_zigzag\n"
                                    "  - _self_\n\nexperiment: mine\nepisode:\n  trials: 2\n",
                                    encoding="utf-8")
    run_dir = tmp_path / "run"
    proc = _oslkit(["-cd", str(mine.parent), "+experiment=mine", f"cache_dir={cache_dir}",
                    f"hydra.run.dir={run_dir}", *QUIET], installed, cache_dir, tmp_path)
    _ok(proc, "a --config-dir experiment extending the plugin's")
    assert len(_rows(run_dir / "trials.csv")) == 2
    config = (run_dir / "config.yaml").read_text(encoding="utf-8")
    assert "experiment: mine" in config and "name: geofence" in config, config


def test_packaged_configs_in_a_multirun(installed: Path, cache_dir: Path, tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _oslkit(["-m", "+experiment=gaussian_zigzag", "episode.trials=2",
                    "policy=zigzag,zigzag_wide", f"cache_dir={cache_dir}",
                    f"hydra.sweep.dir={sweep}", *QUIET], installed, cache_dir, tmp_path)
    _ok(proc, "a multirun over the plugin's experiment and policy preset")
    legs = [(sweep / job / "config.yaml").read_text(encoding="utf-8") for job in ("0", "1")]
    assert "leg_steps: 8" in legs[0] and "leg_steps: 12" in legs[1], legs
    assert all(len(_rows(sweep / job / "trials.csv")) == 2 for job in ("0", "1"))


def test_bad_sweep_point_of_a_packaged_experiment_is_reported_first(
        installed: Path, cache_dir: Path, tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _oslkit(["-m", "+experiment=gaussian_zigzag", "policy.leg_growth=1.5,0.5",
                    f"cache_dir={cache_dir}", f"hydra.sweep.dir={sweep}", *QUIET],
                   installed, cache_dir, tmp_path)
    assert proc.returncode == 2, (proc.returncode, _tail(proc.stderr))
    assert "leg_growth must be ≥ 1" in proc.stderr and "Traceback" not in proc.stderr
    assert "sweep job with: +experiment=gaussian_zigzag policy.leg_growth=0.5" in proc.stderr
    assert "searchpath" not in proc.stderr, proc.stderr
    assert not sweep.exists(), "the multirun folder was created before the check"


_COMPOSE = """
import sys
from oslkit.app import compose

cfg = compose(["+experiment=gaussian_zigzag", "episode.trials=4"])
assert (cfg.experiment, cfg.policy.name, cfg.plume_source.name, cfg.episode.trials) == (
    "gaussian_zigzag", "zigzag", "gaussian", 4), cfg
assert cfg.sensors.fence.name == "geofence", cfg.sensors
cfg = compose(["policy=zigzag_wide", "plume_source=gaussian"])
assert (cfg.policy.name, cfg.policy.leg_steps) == ("zigzag", 12), cfg.policy
# a user's own hydra.searchpath is kept, ahead of the plugins' folders
cfg = compose([f"hydra.searchpath=[file://{sys.argv[1]}]", "+experiment=mine"])
assert (cfg.experiment, cfg.policy.name) == ("mine", "zigzag"), cfg
print("ok")
"""


def test_compose_finds_the_packaged_experiment(installed: Path, cache_dir: Path,
                                               tmp_path: Path) -> None:
    (tmp_path / "experiment").mkdir()
    (tmp_path / "experiment" / "mine.yaml").write_text(
        "# @package _global_\ndefaults:\n  - gaussian_zigzag\n  - _self_\nexperiment: mine\n",
        encoding="utf-8")
    proc = _python(["-c", _COMPOSE, str(tmp_path)], installed, cache_dir, tmp_path)
    _ok(proc, "compose() with the example installed")
    assert proc.stdout.strip().endswith("ok")


def test_geofence_acts_only_when_configured(installed: Path, cache_dir: Path,
                                            tmp_path: Path) -> None:
    # Starts near the top edge: outside the plume, the widening zigzag leaves the area.
    common = ["policy=zigzag", "plume_source=gaussian", "episode.trials=6",
              "episode.time_limit_s=150", "episode.start.x_range=[100,190]",
              "episode.start.y_range=[80,95]", f"cache_dir={cache_dir}", *QUIET]
    free, fenced = tmp_path / "free", tmp_path / "fenced"
    proc = _oslkit([*common, f"hydra.run.dir={free}"], installed, cache_dir, tmp_path)
    _ok(proc, "the run without a geofence")
    proc = _oslkit([*common, f"hydra.run.dir={fenced}", "+sensor@sensors.fence=geofence",
                    "sensors.fence.max_speed_mps=0.02"], installed, cache_dir, tmp_path)
    _ok(proc, "the run with a geofence")

    free_trials, fenced_trials = _rows(free / "trials.csv"), _rows(fenced / "trials.csv")
    free_speed = max(float(r["speed_mps"]) for r in _rows(free / "steps.csv") if r["speed_mps"])
    fenced_speed = max(float(r["speed_mps"]) for r in _rows(fenced / "steps.csv") if r["speed_mps"])
    # Without the sensor in the config the installed veto hook changes nothing ...
    assert free_speed > 0.02, f"unfenced run never exceeded 0.02 m/s (max {free_speed})"
    assert any(r["outcome"] == "out_of_bounds" for r in free_trials), (
        f"precondition: some unfenced robot should leave the area: {free_trials}")
    # ... and with it, speeds are clamped and no robot leaves the area.
    assert fenced_speed <= 0.02 + 1e-9, f"geofence let {fenced_speed} m/s through (limit 0.02)"
    assert not any(r["outcome"] == "out_of_bounds" for r in fenced_trials), fenced_trials


# Contract checks of the example's components through oslkit.testing.check_registered, on a
# session whose registry holds the example's registrations plus only what the run config needs,
# so a broken or unconfigurable component of some other installed plugin cannot fail this test.
_CONTRACTS = """
import json
from oslkit.app import compose
from oslkit.registry import REGISTRABLE_KINDS, Registry
from oslkit.session import Session
from oslkit.testing import check_registered

OURS = {"oslkit_example", "oslkit_example_geofence"}
cfg = compose(["output.progress=false", "plume_source=gaussian", "policy=zigzag"])
session = Session(cfg)
needed = {(slot, str(cfg[slot].name)) for slot in
          ("task", "plume_source", "world", "platform", "encoder", "retriever", "llm_backend",
           "policy", "actuator") if slot in cfg}
needed |= {("sensor", str(node.name)) for node in cfg.sensors.values()}
only = Registry()
for kind in REGISTRABLE_KINDS:
    for reg in session.registry.entries(kind):
        if reg.plugin in OURS or (kind, reg.name) in needed:
            only.add(kind, reg.name, reg.cls, plugin=reg.plugin,
                     distribution=reg.distribution, version=reg.version)
with Session(cfg, pm=session.pm, registry=only) as checked_session:
    print(json.dumps(check_registered(session=checked_session)))
"""


def test_contract_checks_cover_the_example(installed: Path, cache_dir: Path, tmp_path: Path) -> None:
    proc = _python(["-c", _CONTRACTS], installed, cache_dir, tmp_path)
    _ok(proc, "check_registered() over the example's components")
    checked = json.loads(proc.stdout.strip().splitlines()[-1])
    for name in ("plume_source:gaussian", "policy:zigzag", "sensor:noisy_chemical",
                 "sensor:geofence"):
        assert name in checked, f"{name} was not checked; checked: {checked}"


# ------------------------------------------------------------------------- the installed code
@pytest.fixture
def example(installed: Path, monkeypatch: pytest.MonkeyPatch):
    """The installed ``oslkit_example`` package, imported from the pip target folder."""
    monkeypatch.syspath_prepend(str(installed))
    import oslkit_example

    assert Path(oslkit_example.__file__).is_relative_to(installed), oslkit_example.__file__
    return oslkit_example


def _context(slot: str, **components):
    from oslkit.interfaces import BuildContext

    return BuildContext(slot=slot, rng=np.random.default_rng(0), components=components)


def test_gaussian_plume_matches_the_formula(example) -> None:
    from oslkit.testing import check_plume_source
    from oslkit_example.gaussian import GaussianConfig, GaussianPlumeSource

    cfg = GaussianConfig()
    plume = GaussianPlumeSource(cfg, _context("plume_source"))
    check_plume_source(plume)
    s_units, y_units = 100.0, 7.0
    s, y = s_units * cfg.unit_m, y_units * cfg.unit_m
    sy, sz = cfg.sigma_y0_m + cfg.spread_y * s, cfg.sigma_z0_m + cfg.spread_z * s
    # ground-level release and sensor: the reflection doubles the 1/(2π σy σz U) term
    expected = (cfg.emission_rate_gps / (math.pi * sy * sz * cfg.wind_speed_mps)
                * math.exp(-y ** 2 / (2 * sy ** 2)))
    xy = np.array([[cfg.source_x + s_units, cfg.source_y + y_units],
                   [cfg.source_x + s_units, cfg.source_y - y_units]])
    c = plume.concentration(xy, 0)
    assert c[0] == pytest.approx(expected, rel=1e-12) and c[1] == pytest.approx(c[0])
    at_source = plume.concentration(np.array([[cfg.source_x, cfg.source_y]]), 0)[0]
    assert plume.concentration_scale == pytest.approx(at_source)
    far = np.array([[-1e4, 5e3], [cfg.x_max, cfg.y_min]])  # wind is defined off the map too
    assert np.array_equal(plume.wind(far, 3), [[cfg.wind_speed_mps, 0.0]] * 2)
    assert np.array_equal(plume.concentration(xy, 0), plume.concentration(xy, 99))


def test_gaussian_elevated_release_peaks_downwind(example) -> None:
    from oslkit_example.gaussian import GaussianConfig, GaussianPlumeSource

    plume = GaussianPlumeSource(GaussianConfig(source_height_m=0.2), _context("plume_source"))
    x = np.linspace(20, 300, 281)
    centre = plume.concentration(np.stack([x, np.zeros_like(x)], 1), 0)
    assert np.argmax(centre) > 0, "an elevated release should touch down downwind"
    assert plume.concentration_scale == pytest.approx(centre.max(), rel=1e-3)


@pytest.mark.parametrize("kwargs", [dict(wind_speed_mps=0.0), dict(source_x=-5.0),
                                    dict(x_min=10.0, x_max=5.0), dict(spread_y=-0.1)])
def test_gaussian_config_rejects_bad_values(example, kwargs) -> None:
    from oslkit_example.gaussian import GaussianConfig

    with pytest.raises(ValueError):
        GaussianConfig(**kwargs)


def _obs(c_norm, ids):
    from oslkit.testing import make_observation
    from oslkit.types import Observation

    n = len(ids)
    base = make_observation(n)
    c = np.asarray(c_norm, dtype=float)
    return Observation(step=0, time_s=0.0, agent_ids=np.asarray(ids), position=base.position,
                       heading_rad=base.heading_rad, concentration=c, concentration_norm=c,
                       wind_u=base.wind_u, wind_v=base.wind_v)


def test_zigzag_legs_alternate_and_state_is_per_robot(example) -> None:
    from oslkit.testing import check_policy
    from oslkit.types import Encoded, Retrieved
    from oslkit_example.zigzag import SURGE, ZAG, ZIG, ZigzagConfig, ZigzagPolicy

    policy = ZigzagPolicy(ZigzagConfig(leg_steps=4, leg_growth=1.0), _context("policy"))
    check_policy(policy)
    policy.reset(2)
    seq = []
    for step in range(10):  # robot 0 out of the plume throughout; robot 1 only every other step
        ids = [0, 1] if step % 2 == 0 else [0]
        d = policy.decide(_obs([0.0] * len(ids), ids), Encoded(), Retrieved.empty(len(ids)))
        seq.append(int(d.actions[0]))
    # a half leg (2 steps) to the first side, then full legs of 4, alternating
    assert seq == [ZIG, ZIG, ZAG, ZAG, ZAG, ZAG, ZIG, ZIG, ZIG, ZIG]
    d = policy.decide(_obs([0.5, 0.0], [0, 1]), Encoded(), Retrieved.empty(2))
    # robot 1 has decided 5 times (2 ZIG, then ZAG ×3): its own counter, not robot 0's
    assert d.actions.tolist() == [SURGE, ZAG]
    d = policy.decide(_obs([0.0], [0]), Encoded(), Retrieved.empty(1))
    assert d.actions.tolist() == [ZAG], "after a loss the first side alternates"


def test_zigzag_tilted_legs_bring_their_own_action_set(example) -> None:
    from oslkit.types import WIND_RELATIVE
    from oslkit_example.zigzag import zigzag_actions

    assert zigzag_actions(0.0) is WIND_RELATIVE
    tilted = zigzag_actions(30.0)
    heading = tilted.headings(np.array([0, 1, 2]), np.zeros(3))  # wind blowing towards +x
    assert np.allclose(heading, [math.pi, math.radians(120), math.radians(-120)])


def test_noisy_chemical_lags_per_robot(example) -> None:
    from oslkit.testing import check_sensor
    from oslkit.types import RobotState
    from oslkit_example.gaussian import GaussianConfig, GaussianPlumeSource
    from oslkit_example.sensors import NoisyChemicalConfig, NoisyChemicalSensor

    plume = GaussianPlumeSource(GaussianConfig(), _context("plume_source"))
    sensor = NoisyChemicalSensor(NoisyChemicalConfig(noise_fraction=0.0, time_constant_s=1.0),
                                 _context("sensors.chemical", plume_source=plume))
    check_sensor(sensor, plume.area)
    sensor.reset(2)
    far, near = [250.0, 90.0], [30.0, 0.0]
    first = sensor.read(RobotState(np.array([far, far]), np.zeros(2)), 0, np.arange(2))
    second = sensor.read(RobotState(np.array([near]), np.zeros(1)), 1, np.array([1]))
    truth = plume.concentration(np.array([far, near]), 0)
    assert first["concentration"][0] == pytest.approx(truth[0])  # the first reading is direct
    gain = 1 - math.exp(-1.0)
    assert second["concentration"][0] == pytest.approx(truth[0] + gain * (truth[1] - truth[0]))


def test_geofence_limit_clamps_and_cuts(example) -> None:
    from oslkit.types import Command
    from oslkit_example.gaussian import GaussianConfig, GaussianPlumeSource
    from oslkit_example.geofence import GeofenceConfig, GeofenceSensor

    plume = GaussianPlumeSource(GaussianConfig(), _context("plume_source"))
    fence = GeofenceSensor(GeofenceConfig(margin=5.0, max_speed_mps=0.03),
                           _context("sensors.fence", plume_source=plume))
    obs = _obs([0.0, 0.0], [0, 1])
    obs = type(obs)(**{**obs.__dict__, "position": np.array([[150.0, 0.0], [7.0, 0.0]])})
    slow = Command(heading_rad=np.array([0.0, np.pi]), speed_mps=np.array([0.02, 0.0]))
    assert fence.limit(obs, slow) is None, "a command within the limits must pass unchanged"
    fast = Command(heading_rad=np.array([0.0, np.pi]), speed_mps=np.array([0.04, 0.04]))
    out = fence.limit(obs, fast)
    # robot 0: clamped to 0.03 m/s; robot 1: would reach x = 4, the fence is at x = 5
    assert out.speed_mps[0] == pytest.approx(0.03)
    assert out.speed_mps[1] == pytest.approx(0.02)  # 2 map units of 1 cm in 1 s
    assert out.heading_rad[1] == pytest.approx(np.pi)
    assert fast.speed_mps.tolist() == [0.04, 0.04], "the proposed command must not be modified"
    with pytest.raises(ValueError, match="no room"):
        GeofenceSensor(GeofenceConfig(margin=150.0), _context("sensors.fence", plume_source=plume))


# ------------------------------------------------------------------------- config folders
class _ConfigPlugin:
    """A plugin object that registers config folders (pluggy names it after ``__name__``)."""

    def __init__(self, name: str, *folders: object) -> None:
        self.__name__ = name
        self.folders = folders

    @hookimpl
    def register_config_dirs(self, register) -> None:
        for folder in self.folders:
            register(folder)


def _experiment_folder(root: Path, name: str = "tiny", trials: int = 2) -> Path:
    (root / "experiment").mkdir(parents=True)
    (root / "experiment" / f"{name}.yaml").write_text(
        f"# @package _global_\nexperiment: {name}\nepisode:\n  trials: {trials}\n",
        encoding="utf-8")
    return root


def _fails_at_startup(capsys: pytest.CaptureFixture, *plugins: object) -> str:
    """The one-line error of a run with these plugins (exit 2, no traceback, no folder)."""
    from oslkit.app import run_hydra
    from oslkit.plugins import make_plugin_manager

    status = run_hydra(["episode.trials=1"], pm=make_plugin_manager(plugins=plugins))
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("oslkit: error: ") and "Traceback" not in err, err
    return err


def test_a_registered_folder_is_on_the_search_path(tmp_path: Path) -> None:
    from oslkit.app import compose
    from oslkit.plugins import make_plugin_manager

    pm = make_plugin_manager(plugins=[_ConfigPlugin("alpha", _experiment_folder(tmp_path / "a"))])
    cfg = compose(["+experiment=tiny", "output.progress=false"], pm=pm)
    assert (cfg.experiment, cfg.episode.trials) == ("tiny", 2)


def test_a_name_clash_between_plugins_is_reported(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    a, b = _experiment_folder(tmp_path / "a"), _experiment_folder(tmp_path / "b", trials=3)
    err = _fails_at_startup(capsys, _ConfigPlugin("alpha", a), _ConfigPlugin("beta", b))
    assert "config 'experiment/tiny.yaml' is provided by both plugin 'alpha'" in err, err
    assert "plugin 'beta'" in err and str(a) in err and str(b) in err, err


def test_a_plugin_config_may_not_shadow_oslkits_own(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture) -> None:
    folder = _experiment_folder(tmp_path / "a", name="original_moth")
    err = _fails_at_startup(capsys, _ConfigPlugin("alpha", folder))
    assert "'experiment/original_moth.yaml' is provided by both oslkit's own config" in err, err


@pytest.mark.parametrize("where, message", [
    ("missing", "does not exist"),
    ("relative", "is relative"),
    ("pkg://oslkit_no_such_package.conf", "cannot be imported"),
    ("pkg://oslkit_example", "not a regular package"),  # a namespace folder (see below)
])
def test_a_bad_config_folder_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture,
                                         monkeypatch: pytest.MonkeyPatch, where: str,
                                         message: str) -> None:
    if where == "missing":
        where = str(tmp_path / "nope")
    elif where == "relative":
        where = "conf"
    else:  # a folder without __init__.py, importable as a namespace package
        (tmp_path / "oslkit_example").mkdir()
        monkeypatch.syspath_prepend(str(tmp_path))
        monkeypatch.delitem(sys.modules, "oslkit_example", raising=False)
    err = _fails_at_startup(capsys, _ConfigPlugin("alpha", where))
    assert "plugin 'alpha': register_config_dirs" in err and message in err, err


def test_search_path_override_merges_in_order() -> None:
    from oslkit.searchpath import BUILTIN, ConfigDir, with_search_path

    dirs = [ConfigDir(BUILTIN, "pkg://oslkit.conf", "", ()),
            ConfigDir("alpha", "pkg://alpha.conf", "", ("experiment/a",))]
    assert with_search_path(["x=1"], dirs[:1]) == ["x=1"], "no plugin folder: unchanged"
    assert with_search_path(["hydra.searchpath=[file:///u]", "x=1"], dirs, ["file:///cd"]) == [
        "hydra.searchpath=['file:///cd','file:///u','pkg://alpha.conf']", "x=1"]


# The issue's own reproduction: the example's speed clamp, asked for by its sensor, through
# Gymnasium's make_vec (the RL environment opens the run's lifecycle, so the monitor is armed at
# on_run_start exactly as in an evaluation run).
_GYM_CLAMP = """
import json, sys
import numpy as np
import gymnasium as gym
import oslkit_plugins.dqn.gym as oslgym
overrides = ["+experiment=original_moth", "output.progress=false"] + sys.argv[1:]
envs = gym.make_vec(oslgym.ENV_ID, num_envs=4, overrides=overrides)
envs.reset(seed=0)
sim = envs.unwrapped.simulator
start = sim.actuator.state.position.copy()
for _ in range(5):
    envs.step(np.full(4, 2))
moved = float(np.hypot(*(sim.actuator.state.position - start).T).max())
envs.close()
print(json.dumps({"moved": moved}))
"""


def test_geofence_clamp_acts_in_the_gymnasium_vector_env(installed: Path, cache_dir: Path,
                                                         tmp_path: Path) -> None:
    pytest.importorskip("gymnasium", reason="the Gymnasium interface needs oslkit[rl]")
    start = ["episode.start.mode=fixed", "episode.start.positions=[[100,0]]"]
    free = _python(["-c", _GYM_CLAMP, *start], installed, cache_dir, tmp_path)
    _ok(free, "make_vec without the geofence sensor")
    fenced = _python(["-c", _GYM_CLAMP, *start, "+sensor@sensors.fence=geofence",
                      "sensors.fence.max_speed_mps=1e-6"], installed, cache_dir, tmp_path)
    _ok(fenced, "make_vec with the geofence sensor")
    moved_free = json.loads(free.stdout.strip().splitlines()[-1])["moved"]
    moved_fenced = json.loads(fenced.stdout.strip().splitlines()[-1])["moved"]
    assert moved_free > 1.0, f"precondition: unclamped robots move (moved {moved_free})"
    # 5 steps at ≤ 1e-6 m/s of 1 s each are ≤ 5e-6 m = 5e-4 map units (1 unit = 1 cm)
    assert moved_fenced <= 5e-4 + 1e-12, f"the clamp did not act: moved {moved_fenced} units"
