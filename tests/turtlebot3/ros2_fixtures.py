"""ROS 2 fixtures of the Turtlebot3 tests (imported by conftest.py; docs/ros.md).

A Python process runs one ROS (ROS 1's and ROS 2's message packages have the same names), and
this test process runs ROS 1 (ros1_fixtures.py: rospy's node, the contract checks on a local
rosmaster). So **every ROS 2 node of the tests is a subprocess** — the simulated robot, the
robot-side sensor node, and the PC side too (``ros2_nodes.py``: the transport, the ``ros2``
platform, the actuator, a Session) — and this process, which never imports rclpy, drives them
through their stdin and reads their JSON lines.

* ``ros2_installed``: skips, with the install command, where rclpy is not installed (looked up
  without importing it);
* ``ros2_env``: the environment of one test's ROS 2 processes: a random ``ROS_DOMAIN_ID`` of its
  own (tests running side by side never see each other's nodes), discovery on localhost only,
  ROS's log files under the test's temporary folder;
* ``ros2_process``: ``ros2_process(argv, name)`` → a running :class:`Ros2Process` in that
  environment, stopped (stdin closed, or SIGTERM for a node that reads no stdin) at the end of
  the test;
* ``ros2_node``: ``ros2_node(mode, *args)``: ``ros2_process`` running ``ros2_nodes.py``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import queue
import random
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import pytest

ROS2_NODES = Path(__file__).with_name("ros2_nodes.py")
#: generous: a loaded 2-core CI machine
TIMEOUT_S = 30.0
#: the domain ids that are safe from the ephemeral ports (ROS 2's docs), less 0 (the default)
DOMAIN_IDS = [*range(1, 102), *range(215, 233)]


@pytest.fixture(scope="session")
def ros2_installed() -> None:
    """Skips, with the install command, where ROS 2 (rclpy) is not installed."""
    from oslkit_plugins.turtlebot3.ros.loader import PIP_INSTALL_ROS2

    if importlib.util.find_spec("rclpy") is None:
        pytest.skip(f"ROS 2 (rclpy) is not installed here: {PIP_INSTALL_ROS2}")


def ros2_environ(env: dict[str, str], folder: Path) -> dict[str, str]:
    """``env`` for ROS 2 processes of their own: a random ``ROS_DOMAIN_ID``, discovery on
    localhost only, ROS's files in ``folder``."""
    from oslkit_plugins.turtlebot3.ros.ros2 import discovery_environment

    env = dict(env)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.update(discovery_environment(True, env))
    env.update(ROS_DOMAIN_ID=str(random.choice(DOMAIN_IDS)), PYTHONUNBUFFERED="1",
               ROS_LOG_DIR=str(folder / "ros-log"), ROS_HOME=str(folder / "ros-home"))
    return env


@pytest.fixture
def ros2_env(ros2_installed, tmp_path: Path) -> dict[str, str]:
    """The environment of this test's ROS 2 processes (a domain of its own, localhost)."""
    return ros2_environ(dict(os.environ), tmp_path)


class Ros2Process:
    """A ROS 2 subprocess: its stdout lines in a queue (``READY`` sets :attr:`ready`, JSON lines
    are parsed; a probe's received messages, lines with a ``topic``, go to :attr:`messages`
    instead, so that answers to commands never pass them by), its stderr in a file, its stdin
    for commands."""

    def __init__(self, argv: list[str], env: dict[str, str], log_path: Path,
                 reads_stdin: bool = True) -> None:
        self.log_path, self.reads_stdin = log_path, reads_stdin
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(argv, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self._log, text=True,
                                     encoding="utf-8", bufsize=1)
        self.lines: queue.Queue[Any] = queue.Queue()
        #: the messages a probe received, in order (``{"topic", "msg", "t"}``)
        self.messages: list[dict] = []
        self._received = threading.Condition()
        self.ready = threading.Event()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            line = line.strip()
            if line == "READY":
                self.ready.set()
            elif line.startswith("{"):
                item = json.loads(line)
                if "topic" in item:
                    with self._received:
                        self.messages.append(item)
                        self._received.notify_all()
                else:
                    self.lines.put(item)

    def received(self, topic: str) -> list[dict]:
        """The messages received on ``topic`` so far."""
        with self._received:
            return [m for m in self.messages if m["topic"] == topic]

    def wait_received(self, topic: str, n: int, timeout_s: float = TIMEOUT_S) -> list[dict]:
        """The first ``n`` messages on ``topic``, once they are there."""
        with self._received:
            ok = self._received.wait_for(lambda: len(self.received(topic)) >= n, timeout_s)
        assert ok, f"{n} message(s) on {topic} did not come in {timeout_s:g} s: {self.output()}"
        return self.received(topic)[:n]

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")[-4000:]

    def wait_ready(self, timeout_s: float = TIMEOUT_S) -> "Ros2Process":
        if not self.ready.wait(timeout_s):
            self.stop()
            raise AssertionError(f"{self.proc.args[1:3]} did not start in {timeout_s:g} s "
                                 f"(exit {self.proc.poll()}): {self.output()}")
        return self

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def next(self, timeout_s: float = TIMEOUT_S,
             where: Optional[Callable[[Any], bool]] = None) -> Any:
        """The next JSON line (that ``where`` accepts; the others are dropped)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                item = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"{self.proc.args[1:3]} said nothing (more) in "
                                     f"{timeout_s:g} s (exit {self.proc.poll()}): "
                                     f"{self.output()}") from None
            if where is None or where(item):
                return item

    def ask(self, line: str, timeout_s: float = TIMEOUT_S) -> Any:
        self.send(line)
        return self.next(timeout_s)

    def check_running(self) -> None:
        assert self.proc.poll() is None, f"{self.proc.args[1:3]} exited " \
                                         f"{self.proc.returncode}: {self.output()}"

    def stop(self) -> None:
        """End of input (the nodes leave their loop and shut down) or, for a node that reads
        none, SIGTERM; then SIGTERM, then kill."""
        proc = self.proc
        if proc.poll() is None:
            try:
                proc.stdin.close()
                if not self.reads_stdin:
                    proc.terminate()
                proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=10)
        self._log.close()


@pytest.fixture
def ros2_process(ros2_env, tmp_path: Path) -> Iterator[Callable[..., Ros2Process]]:
    """``ros2_process(argv, name, reads_stdin=True)`` → a :class:`Ros2Process` (not waited for),
    stopped at the end of the test."""
    procs: list[Ros2Process] = []

    def _start(argv: list[str], name: str, reads_stdin: bool = True) -> Ros2Process:
        procs.append(Ros2Process(argv, ros2_env, tmp_path / f"{name}-{len(procs)}.log",
                                 reads_stdin))
        return procs[-1]

    yield _start
    for proc in reversed(procs):
        proc.stop()


@pytest.fixture
def ros2_node(ros2_process) -> Callable[..., Ros2Process]:
    """``ros2_node(mode, *args)`` → a running ``ros2_nodes.py`` (READY)."""

    def _start(mode: str, *args: str) -> Ros2Process:
        return ros2_process([sys.executable, str(ROS2_NODES), mode, *args], mode).wait_ready()

    return _start
