"""The PC-side container recipe (hardware/docker), read as text: no container runtime is needed
(none was on the development machine; the image has never been built). Its ROS packages are
.ci/run's ROS1_DEBS and the loader's install hint, so the three cannot drift."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import yaml

from oslkit_plugins.turtlebot3.ros.loader import APT_PACKAGES

REPO = Path(__file__).resolve().parents[2]
DOCKER = REPO / "hardware" / "docker"


def instructions(path: Path) -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) of a Dockerfile: comments dropped, continuations joined."""
    out: list[tuple[str, str]] = []
    pending = ""
    for line in path.read_text().splitlines():
        if line.lstrip().startswith("#") or not line.strip():
            continue
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        full = pending + line
        pending = ""
        word, _, rest = full.strip().partition(" ")
        out.append((word.upper(), rest.strip()))
    assert not pending, "a continuation line at the end of the Dockerfile"
    return out


def apt_packages(run: str) -> list[str]:
    """The packages of the ``apt-get install`` in a RUN's shell command."""
    words = shlex.split(run)
    while words:
        cut = words.index("&&") if "&&" in words else len(words)
        command, words = words[:cut], words[cut + 1:]
        if "apt-get" in command and "install" in command:
            return [w for w in command[command.index("install") + 1:] if not w.startswith("-")]
    return []


def ci_ros1_debs() -> list[str]:
    match = re.search(r'^ROS1_DEBS="([^"]+)"', (REPO / ".ci" / "run").read_text(), re.M)
    assert match, ".ci/run no longer sets ROS1_DEBS"
    return match.group(1).split()


def test_the_dockerfile_installs_ci_s_ros_packages_and_socat():
    steps = instructions(DOCKER / "Dockerfile")
    assert steps[0] == ("FROM", "python:3.11-bookworm")
    runs = [args for word, args in steps if word == "RUN"]
    installs = [apt_packages(r) for r in runs if apt_packages(r)]
    assert len(installs) == 1, installs
    packages = installs[0]
    assert sorted(set(packages) - {"socat"}) == sorted(ci_ros1_debs()) == sorted(APT_PACKAGES)
    assert "socat" in packages and len(packages) == len(set(packages))
    apt_run = next(r for r in runs if apt_packages(r))
    assert "apt-get update" in apt_run and "--no-install-recommends" in apt_run
    assert "rm -rf /var/lib/apt/lists/*" in apt_run  # in the same layer


def test_the_dockerfile_installs_cpu_torch_before_oslkit():
    steps = instructions(DOCKER / "Dockerfile")
    runs = [args for word, args in steps if word == "RUN"]
    torch = next(i for i, r in enumerate(runs) if "torch==2.13.0" in r)
    oslkit = next(i for i, r in enumerate(runs) if "pip install -e '.[all,hardware]'" in r)
    assert torch < oslkit
    copy = next(i for i, (w, _) in enumerate(steps) if w == "COPY")
    assert steps.index(("RUN", runs[torch])) < copy < steps.index(("RUN", runs[oslkit]))
    word, entry = next(s for s in steps if s[0] == "ENTRYPOINT")
    assert json.loads(entry) == ["python", "-m", "oslkit"]  # exec form: signals reach oslkit
    assert json.loads(next(a for w, a in steps if w == "CMD")) == ["hardware", "check"]
    env = " ".join(a for w, a in steps if w == "ENV")
    assert "ROS_MASTER_URI=" in env and "ROS_IP=" not in env  # ROS_IP is the host's, at run time


def test_compose_runs_on_the_hosts_network_with_the_ros_variables():
    compose = yaml.safe_load((DOCKER / "compose.yaml").read_text())
    service = compose["services"]["oslkit"]
    assert service["network_mode"] == "host"
    assert set(service["environment"]) == {"ROS_MASTER_URI", "ROS_IP"}
    assert service["build"]["dockerfile"] == "hardware/docker/Dockerfile"
    assert (DOCKER / service["build"]["context"] / "pyproject.toml").is_file()


def test_the_build_context_leaves_out_the_hosts_venv():
    ignored = (DOCKER / "Dockerfile.dockerignore").read_text().split()
    assert {".venv", ".git", "outputs"} <= set(ignored)
    assert "untested" in (DOCKER / "README.md").read_text().lower()
