"""The README's "Writing a plugin" walkthrough, built and run exactly as documented.

The files and the commands come from the README itself, so the walkthrough cannot drift from
what works. Convention, in the "Writing a plugin" section only:

* a line that is nothing but a bold code span naming a path,
  **`oslkit-upwind/pyproject.toml`**, labels the fenced block directly below it as that file's
  complete text (a label readers see on GitHub too; a first-line comment would not do, because
  Hydra reads ``# @package _global_`` only as an experiment file's first line);
* the ``text`` block drawing the folder tree must list exactly the labelled files;
* every line of a ``bash`` block is a documented command, and every one is run and checked here
  (a command this test does not know how to check fails it, so none goes untested).

The walkthrough is written into a temporary folder and pip-installed from there, for real (not
editable) but offline, into a ``--target`` folder that only this test's subprocesses see on
PYTHONPATH (as tests/test_example_plugin.py installs the example). The commands then run from
the folder that holds the distribution, as the README says; runs get a quiet, short-cut tail
(no plot, no progress bar, the output folder placed by the test) and the session's test cache.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from testenv import cli_env, data_rows, pip_install_offline

try:
    import tomllib
except ImportError:  # Python 3.10
    tomllib = pytest.importorskip("tomli", reason="reading pyproject.toml needs tomllib or tomli")

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "Writing a plugin"
TIMEOUT_S = 180

#: appended to every documented run: quiet, and no figure to draw (the run stays short)
QUIET = ["output.plot=false", "output.progress=false"]

# ------------------------------------------------------------------------ reading the README
def section_text(readme: str | None = None) -> str:
    """The "Writing a plugin" section of ``readme`` (default: README.md), up to the next
    level-2 heading."""
    readme = README.read_text(encoding="utf-8") if readme is None else readme
    match = re.search(rf"^## {re.escape(SECTION)}\n(.*?)(?=^## |\Z)", readme, re.M | re.S)
    assert match, f"README.md has no '## {SECTION}' section"
    return match.group(1)


_LABELLED_BLOCK = re.compile(r"^\*\*`(?P<path>[^`]+)`\*\*\n```[\w-]*\n(?P<body>.*?)^```$",
                             re.M | re.S)
_BLOCK = re.compile(r"^```(?P<lang>[\w-]*)\n(?P<body>.*?)^```$", re.M | re.S)


def documented_files(section: str) -> dict[str, str]:
    """Path (relative to the folder the reader starts in) → the file's text, for every
    labelled block."""
    files: dict[str, str] = {}
    for match in _LABELLED_BLOCK.finditer(section):
        path = match.group("path")
        assert path not in files, f"the README gives {path} twice"
        assert not Path(path).is_absolute() and ".." not in Path(path).parts, path
        files[path] = match.group("body")
    assert files, f"no labelled file blocks (**`path`** above a fence) in '## {SECTION}'"
    return files


def documented_tree(section: str) -> set[str]:
    """The file paths the ``text`` block's folder tree draws (``├── name``, 4 columns a level)."""
    trees = [m.group("body") for m in _BLOCK.finditer(section) if m.group("lang") == "text"]
    assert len(trees) == 1, f"expected one ```text folder tree in '## {SECTION}': {len(trees)}"
    stack: list[str] = []
    paths: set[str] = set()
    for line in trees[0].splitlines():
        match = re.match(r"(?P<indent>[│├└─\s]*)(?P<name>[\w.-]+/?)", line)
        if not match:
            continue
        depth = len(match.group("indent")) // 4
        name = match.group("name")
        del stack[depth:]
        if name.endswith("/"):
            stack.append(name.rstrip("/"))
        else:
            paths.add("/".join([*stack, name]))
    return paths


def documented_commands(section: str) -> list[str]:
    """Every command line of the section's ``bash`` blocks, in order, comments removed."""
    commands = []
    for match in _BLOCK.finditer(section):
        if match.group("lang") == "bash":
            commands += [shlex.join(shlex.split(line, comments=True))
                         for line in match.group("body").splitlines()
                         if shlex.split(line, comments=True)]
    assert commands, f"no ```bash commands in '## {SECTION}'"
    return commands


SECTION_TEXT = section_text()
FILES = documented_files(SECTION_TEXT)
COMMANDS = documented_commands(SECTION_TEXT)


def _is_run(command: str) -> bool:
    """``python -m oslkit <overrides>``: a run (not a subcommand such as ``plugins``)."""
    argv = shlex.split(command)
    return argv[:3] == ["python", "-m", "oslkit"] and all("=" in a for a in argv[3:])


RUNS = [c for c in COMMANDS if _is_run(c)]


# ------------------------------------------------------------------------ the distribution
@dataclass(frozen=True)
class Distribution:
    """The documented distribution, as its pyproject.toml describes it."""

    root: str  # its folder, relative to where the reader starts (``oslkit-upwind``)
    name: str
    version: str
    entry_points: dict[str, str]  # entry-point name → module of the ``oslkit`` group
    packages: list[str]


def distribution() -> Distribution:
    """The one documented ``pyproject.toml``, read."""
    pyprojects = [p for p in FILES if Path(p).name == "pyproject.toml"]
    assert len(pyprojects) == 1, f"expected one pyproject.toml in the README, got {pyprojects}"
    data = tomllib.loads(FILES[pyprojects[0]])
    project = data["project"]
    return Distribution(root=str(Path(pyprojects[0]).parent), name=project["name"],
                        version=project["version"],
                        entry_points=data["project"]["entry-points"]["oslkit"],
                        packages=data["tool"]["setuptools"]["packages"])


def registered_policies() -> list[str]:
    """The policy names the documented modules register (``register("name", …Policy)``)."""
    return [m.group(1) for text in FILES.values()
            for m in re.finditer(r"register\(\"(\w+)\", \w+Policy\)", text)]


def experiment_file(name: str) -> dict[str, Any]:
    """The documented experiment ``name`` (``…/conf/experiment/<name>.yaml``), parsed."""
    paths = [p for p in FILES if p.endswith(f"/conf/experiment/{name}.yaml")]
    assert len(paths) == 1, f"+experiment={name}: the README gives no such file (or several)"
    return yaml.safe_load(FILES[paths[0]])


# --------------------------------------------------------------------------- installing it
@dataclass(frozen=True)
class Walkthrough:
    """The walkthrough written out and installed."""

    base: Path  # the folder the reader starts in: holds the distribution's folder
    target: Path  # where pip installed it (on the subprocesses' PYTHONPATH)


def _tail(text: str, n: int = 3000) -> str:
    """The end of a long output: where a failing subprocess says why."""
    return text[-n:]


def _ok(proc: subprocess.CompletedProcess, what: str) -> None:
    assert proc.returncode == 0, (f"{what} exited {proc.returncode}\n--- stdout ---\n"
                                  f"{_tail(proc.stdout)}\n--- stderr ---\n{_tail(proc.stderr)}")


def _pip_command() -> list[str]:
    """The documented ``pip install <folder>``, as argv (exactly one is documented)."""
    pips = [shlex.split(c) for c in COMMANDS if shlex.split(c)[:2] == ["pip", "install"]]
    assert len(pips) == 1, f"expected one 'pip install …' command in the README, got {pips}"
    return pips[0]


@pytest.fixture(scope="module")
def walkthrough(tmp_path_factory: pytest.TempPathFactory) -> Walkthrough:
    """The README's files written into a temporary folder, and the documented ``pip install``
    run there — offline, without dependencies or build isolation (oslkit and setuptools are the
    test environment's), into a target folder instead of the environment itself, so nothing
    leaks into other tests. Skips where this environment cannot build a wheel offline."""
    base = tmp_path_factory.mktemp("walkthrough")
    for path, text in FILES.items():
        (base / path).parent.mkdir(parents=True, exist_ok=True)
        (base / path).write_text(text, encoding="utf-8")
    target = base / "site"
    argv = _pip_command()
    options = [a for a in argv[2:] if a.startswith("-")]
    assert not options, f"the documented pip command has options this test ignores: {options}"
    sources = [base / a for a in argv[2:]]
    dist = distribution()
    assert [s.resolve() for s in sources] == [(base / dist.root).resolve()], (
        f"'{shlex.join(argv)}' does not install the documented distribution {dist.root}/")
    pip_install_offline(sources, target, base)
    info = target / f"{dist.name.replace('-', '_')}-{dist.version}.dist-info"
    assert info.is_dir(), f"pip installed no {info.name}: {sorted(target.iterdir())}"
    return Walkthrough(base=base, target=target)


def _run(command: str, walkthrough: Walkthrough, cache_dir: Path,
         extra: list[str] | None = None) -> subprocess.CompletedProcess:
    """A documented ``python …`` command, run from the reader's folder with the installed copy
    on PYTHONPATH (the distribution's own source folder is one level down, so it cannot be
    imported instead of the installed one)."""
    argv = shlex.split(command)
    assert argv[0] == "python", command
    env = cli_env(cache_dir)  # UTF-8, no colour, OSLKIT_CACHE_DIR: the session's test cache
    env["PYTHONPATH"] = os.pathsep.join(
        [str(walkthrough.target)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run([sys.executable, *argv[1:], *(extra or [])], capture_output=True,
                          text=True, encoding="utf-8", timeout=TIMEOUT_S, cwd=walkthrough.base,
                          env=env)


# --------------------------------------------------------------------------------- the tests
def test_the_readme_gives_a_complete_distribution() -> None:
    """Every documented file parses, the tree draws exactly them, and the pyproject has the
    sections a newcomer needs: a setuptools build, the project's metadata with its oslkit
    dependency, the oslkit entry point, and the config package."""
    assert documented_tree(SECTION_TEXT) == set(FILES), "the folder tree and the files differ"
    for path, text in FILES.items():
        if path.endswith(".py"):
            compile(text, path, "exec")
        elif path.endswith(".yaml"):
            assert text.startswith("# @package _global_\n"), (
                f"{path}: Hydra reads '# @package _global_' only as the first line")
            yaml.safe_load(text)
    dist = distribution()
    data = tomllib.loads(FILES[f"{dist.root}/pyproject.toml"])
    assert data["build-system"]["build-backend"] == "setuptools.build_meta"
    assert any(r.startswith("setuptools") for r in data["build-system"]["requires"])
    requirements = [re.split(r"[\s<>=!~;\[]", r, maxsplit=1)[0]
                    for r in data["project"]["dependencies"]]
    assert "oslkit" in requirements, f"the project does not depend on oslkit: {requirements}"
    assert dist.entry_points, "the pyproject announces no plugin in the 'oslkit' group"
    for module in dist.entry_points.values():  # "package.module[:object]" → its file
        parts = module.split(":")[0].split(".")
        assert {f"{dist.root}/{'/'.join(parts)}.py",
                f"{dist.root}/{'/'.join(parts)}/__init__.py"} & set(FILES), (
            f"entry point {module}: the README gives no such module")
    for package in dist.packages:  # every listed package is a documented regular package
        assert f"{dist.root}/{package.replace('.', '/')}/__init__.py" in FILES, package


def test_every_documented_command_is_checked() -> None:
    """Each command is one this test runs: pip install, pytest, plugins, or a run."""
    for command in COMMANDS:
        argv = shlex.split(command)
        known = (argv[:2] == ["pip", "install"] or argv[:3] == ["python", "-m", "pytest"]
                 or argv == ["python", "-m", "oslkit", "plugins"] or _is_run(command))
        assert known, f"the README documents '{command}', which this test does not check"
    assert RUNS and any("+experiment=" in c for c in RUNS), "no documented run of the experiment"


def test_the_documented_policy_tests_pass(walkthrough: Walkthrough, cache_dir: Path) -> None:
    """The README's test file (check_policy on a policy built with a BuildContext) passes
    against the installed copy."""
    commands = [c for c in COMMANDS if shlex.split(c)[:3] == ["python", "-m", "pytest"]]
    assert commands, "the README does not say how to run the policy's tests"
    for command in commands:
        # no cache folder in the reader's tree; -p no:… is pytest's, not the README's
        proc = _run(command, walkthrough, cache_dir, ["-p", "no:cacheprovider", "-q"])
        _ok(proc, command)
        assert re.search(r"\b\d+ passed\b", proc.stdout) and "failed" not in proc.stdout, (
            proc.stdout)


def test_plugins_lists_the_plugin_and_its_experiment(walkthrough: Walkthrough,
                                                     cache_dir: Path) -> None:
    """``python -m oslkit plugins`` shows each entry point with its distribution, version, the
    policies it registers and the experiment its config folder ships."""
    assert "python -m oslkit plugins" in COMMANDS
    proc = _run("python -m oslkit plugins", walkthrough, cache_dir)
    _ok(proc, "python -m oslkit plugins")
    dist = distribution()
    rows = {line.split()[0]: line for line in proc.stdout.splitlines() if line.strip()}
    for entry_point in dist.entry_points:
        assert entry_point in rows, f"the plugin {entry_point} is not listed:\n{proc.stdout}"
        assert f"{dist.name} {dist.version}" in rows[entry_point], rows[entry_point]
    listed = " ".join(rows[e] for e in dist.entry_points)
    for policy in registered_policies():
        assert f"policy: {policy}" in listed, f"policy {policy} is not listed: {listed!r}"
    for path in FILES:
        if "/conf/experiment/" in path:
            assert f"experiment/{Path(path).stem}" in listed, f"{path} is not listed: {listed!r}"


@pytest.mark.parametrize("command", RUNS)
def test_the_documented_run_works(command: str, walkthrough: Walkthrough, cache_dir: Path,
                                  tmp_path: Path) -> None:
    """The run ends well, with the documented policy and settings and one trials.csv row per
    documented trial (from ``episode.trials=…`` or else the experiment file)."""
    overrides = dict(a.split("=", 1) for a in shlex.split(command)[3:])
    experiment = experiment_file(overrides["+experiment"]) if "+experiment" in overrides else {}
    chosen = {k: v for d in experiment.get("defaults", []) if isinstance(d, dict)
              for k, v in d.items()}
    expected_policy = overrides.get("policy", chosen.get("override /policy"))
    expected_trials = int(overrides.get("episode.trials",
                                        experiment.get("episode", {}).get("trials", -1)))
    assert expected_policy in registered_policies(), f"{command}: runs no documented policy"
    assert expected_trials > 0, f"{command}: says nowhere how many trials it runs"
    settings = {**experiment.get("policy", {}),
                **{k.split(".", 1)[1]: yaml.safe_load(v) for k, v in overrides.items()
                   if k.startswith("policy.")}}

    run_dir = tmp_path / "run"
    proc = _run(command, walkthrough, cache_dir, [*QUIET, f"hydra.run.dir={run_dir}"])
    _ok(proc, command)
    assert len(data_rows(run_dir / "trials.csv")) == expected_trials
    choices = yaml.safe_load((run_dir / ".hydra" / "hydra.yaml").read_text(encoding="utf-8"))
    assert choices["hydra"]["runtime"]["choices"]["policy"] == expected_policy
    config = yaml.safe_load((run_dir / "config.yaml").read_text(encoding="utf-8"))
    for key, value in settings.items():
        assert config["policy"][key] == value, f"policy.{key}: {config['policy'][key]} ≠ {value}"
    if "experiment" in experiment:
        assert config["experiment"] == experiment["experiment"]
