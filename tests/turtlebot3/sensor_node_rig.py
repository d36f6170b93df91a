"""The robot-side sensor node (hardware/ros1/oslkit_sensor_node.py) as a subprocess of a test,
and a recorder of what a topic carries.

The node runs on this venv's Python with Debian's ROS 1 folder on ``PYTHONPATH`` (as a sourced
Noetic workspace puts /opt/ros/noetic on the robot's) and pyserial from the venv; parameters
are given as rospy's private command-line parameters (``_name:=value``).
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Optional

from serial_rig import TIMEOUT_S

REPO = Path(__file__).resolve().parents[2]
NODE = REPO / "hardware" / "ros1" / "oslkit_sensor_node.py"


def ros_python_path() -> str:
    """The folder holding Debian's (or Noetic's) rospy, as ``load_rospy`` finds it."""
    from oslkit_plugins.turtlebot3.ros import loader

    for folder in loader._candidates():
        if (folder / "rospy" / "__init__.py").is_file():
            return str(folder)
    raise RuntimeError("no rospy folder found")  # ros1_installed skipped the test before


class SensorNodeProcess:
    """``oslkit_sensor_node.py`` on ``master`` with ``params`` (private parameters)."""

    def __init__(self, master: Any, name: str, log_path: Path, **params: Any) -> None:
        self.name = "/" + name
        env = master.env()
        env["PYTHONPATH"] = ros_python_path()
        env["PYTHONUNBUFFERED"] = "1"
        args = [f"__name:={name}"] + [f"_{k}:={v}" for k, v in params.items()]
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen([sys.executable, str(NODE), *args], env=env,
                                     stdout=self._log, stderr=subprocess.STDOUT)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")[-4000:]

    def check_running(self) -> None:
        assert self.proc.poll() is None, f"the sensor node exited {self.proc.returncode}: " \
                                         f"{self.output()}"

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()  # rospy's SIGTERM handler shuts the node down
            try:
                self.proc.wait(timeout=TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=TIMEOUT_S)
        self._log.close()


class TopicRecorder:
    """Every message on ``topic`` (with its publisher's node name), through ``transport``."""

    def __init__(self, transport: Any, topic: str, msg_type: str) -> None:
        self.messages: list[tuple[str, Any]] = []
        self._cond = threading.Condition()
        self.subscription = transport.subscribe(topic, msg_type, self._on_message)

    def _on_message(self, msg: Any) -> None:
        caller = getattr(msg, "_connection_header", {}).get("callerid", "")
        with self._cond:
            self.messages.append((caller, msg))
            self._cond.notify_all()

    def wait_for(self, predicate: Callable[[list[tuple[str, Any]]], bool],
                 timeout_s: float = TIMEOUT_S, what: str = "") -> None:
        with self._cond:
            ok = self._cond.wait_for(lambda: predicate(self.messages), timeout_s)
        assert ok, f"timed out after {timeout_s:g} s waiting for {what or 'messages'}"

    def snapshot(self) -> list[tuple[str, Any]]:
        with self._cond:
            return list(self.messages)

    def close(self) -> None:
        self.subscription.close()


def wait_until(condition: Callable[[], bool], what: str, timeout_s: float = TIMEOUT_S,
               check: Optional[Callable[[], None]] = None) -> None:
    """Poll ``condition`` (every 20 ms) until it holds; ``check`` runs each time (a node that
    died fails at once)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if check is not None:
            check()
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(0.02)


def diagnostic_values(array: Any) -> dict[str, dict[str, str]]:
    """``diagnostic_msgs/DiagnosticArray`` → status name → {key: value}."""
    return {s.name: {kv.key: kv.value for kv in s.values} for s in array.status}
