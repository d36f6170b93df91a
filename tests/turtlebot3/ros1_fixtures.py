"""ROS 1 fixtures of the Turtlebot3 tests (imported by conftest.py; docs/ros.md).

* ``ros1_installed``: skips, with the install command, where ROS 1 is not installed;
* ``ros_master``: a real ``rosmaster --core`` on a free port of 127.0.0.1 for the session (this
  process's :func:`~oslkit_plugins.turtlebot3.ros.master.shared_master`, which the ros1
  platform's contract check shares: rospy binds a process's one node to one master), stopped at
  the end;
* ``ros_transport``: this test process's ROS 1 node on that master (wall clock);
* ``ros_node``: ``ros_node(mode, *args)`` starts ``ros1_nodes.py`` as a node of its own (a
  subprocess; rospy allows one node per process), terminated at the end of the test.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable, Iterator

import pytest

ROS1_NODES = Path(__file__).with_name("ros1_nodes.py")


def _need_ros1() -> None:
    from oslkit.extras import MissingDependencyError
    from oslkit_plugins.turtlebot3.ros.loader import APT_INSTALL, load_rospy

    if shutil.which("rosmaster") is None:
        pytest.skip(f"ROS 1 is not installed here (no rosmaster): {APT_INSTALL}")
    try:
        load_rospy("the ROS 1 tests")
    except MissingDependencyError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def ros1_installed() -> None:
    """Skips, with the install command, where ROS 1 (rospy, rosmaster) is not installed."""
    _need_ros1()


@pytest.fixture(scope="session")
def ros_master(ros1_installed) -> Iterator[object]:
    """The session's rosmaster on 127.0.0.1 (a LocalMaster: ``.uri``, ``.port``, ``.env()``)."""
    from oslkit_plugins.turtlebot3.ros.master import shared_master

    master = shared_master()
    yield master
    master.stop()


@pytest.fixture(scope="session")
def ros_transport(ros_master) -> Iterator[object]:
    """This process's ROS 1 node on ``ros_master``, following wall time."""
    from oslkit_plugins.turtlebot3.ros import Ros1Settings, Ros1Transport

    transport = Ros1Transport(Ros1Settings(master_uri=ros_master.uri, ros_ip="127.0.0.1",
                                           node_name="oslkit_test", use_sim_time=False),
                              by="the ROS 1 tests")
    transport.connect()
    yield transport
    transport.shutdown()


@pytest.fixture
def ros_node(ros_master) -> Iterator[Callable[..., subprocess.Popen]]:
    """``ros_node(mode, *args)`` → a running ``ros1_nodes.py`` node on ``ros_master`` (its
    stdout a line-buffered text pipe), terminated at the end of the test."""
    procs: list[subprocess.Popen] = []

    def _start(mode: str, *args: str) -> subprocess.Popen:
        env = ros_master.env()
        env["PYTHONUNBUFFERED"] = "1"
        proc = subprocess.Popen([sys.executable, str(ROS1_NODES), mode, *args], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                encoding="utf-8", bufsize=1)
        procs.append(proc)
        return proc

    yield _start
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
