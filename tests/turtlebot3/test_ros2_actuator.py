"""The ``turtlebot3`` actuator on the ``ros2`` platform, driving a simulated Turtlebot3 over ROS 2.

The simulated robot (``sim_turtlebot.py --ros 2``) integrates ``/cmd_vel`` and publishes
``/odom`` at 30 Hz, reporting every Twist it receives; the actuator runs in a ROS 2 process of
its own (``ros2_nodes.py actuator``: a test process runs one ROS, ros2_fixtures.py). The
checks are ROS 1's (test_ros_actuator.py) where they are cheap: heading control within the
turn limit, a zero Twist last on close, the odometry watchdog.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import pytest

from ros2_fixtures import Ros2Process

SIM = Path(__file__).with_name("sim_turtlebot.py")
ROS2_NODES = Path(__file__).with_name("ros2_nodes.py")
_ns = itertools.count()


class Robot:
    """The simulated robot: the Twists it received, in order, and its other answers."""

    def __init__(self, proc: Ros2Process, ns: str) -> None:
        self.proc, self.ns = proc, ns
        self.twists: list[dict] = []
        self.events: list[dict] = []

    def drain(self) -> list[dict]:
        while not self.proc.lines.empty():
            msg = self.proc.lines.get()
            (self.twists if "v" in msg else self.events).append(msg)
        return self.twists

    def last_is_zero(self) -> bool:
        twists = self.drain()
        return bool(twists) and twists[-1]["v"] == 0.0 and twists[-1]["w"] == 0.0

    def send(self, line: str) -> dict:
        self.proc.send(line)
        deadline = time.monotonic() + 10
        while not self.events:
            assert time.monotonic() < deadline, f"the robot did not answer {line!r}"
            self.drain()
            time.sleep(0.01)
        return self.events.pop(0)


def wait_until(condition: Callable[[], bool], timeout: float = 15.0, what: str = "it") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


@pytest.fixture
def robot_and_actuator(ros2_process) -> Callable[..., tuple[Robot, Ros2Process]]:
    """``robot_and_actuator(**settings)`` → (the simulated robot in a namespace of its own, the
    actuator process driving it), both stopped at the end of the test."""

    def _start(**settings: Any) -> tuple[Robot, Ros2Process]:
        ns = f"t{next(_ns)}"
        sim = ros2_process([sys.executable, str(SIM), "--ros", "2", "--ns", ns], "sim")
        act = ros2_process([sys.executable, str(ROS2_NODES), "actuator", ns,
                            json.dumps(settings)], "actuator")
        return Robot(sim.wait_ready(), ns), act.wait_ready()

    return _start


def state(answer: dict) -> tuple[list[float], float]:
    assert "state" in answer, answer
    return answer["state"]["position"][0], answer["state"]["heading"][0]


def test_turns_toward_the_commanded_heading_within_the_turn_limit(robot_and_actuator):
    robot, act = robot_and_actuator()
    position, heading = state(act.ask("reset 100 0 0"))
    assert position == pytest.approx([100.0, 0.0]) and heading == pytest.approx(0.0)
    t0 = time.monotonic()
    act.send(f"apply {math.pi / 2} 0.1 4")
    steps = [state(act.next()) for _ in range(4)]
    elapsed = time.monotonic() - t0
    headings = [0.0] + [h for _, h in steps]
    assert all(b >= a - 1e-3 for a, b in zip(headings, headings[1:])), headings  # toward +π/2
    assert 0.3 < headings[-1] <= 0.3 * elapsed + 0.05  # turning, at ≤ 0.3 rad/s
    x, y = steps[-1][0]
    assert x > 100.0 + 5 and y > 0.5  # moving on an arc, to +y
    twists = robot.drain()
    assert twists and max(abs(t["w"]) for t in twists) == pytest.approx(0.3)  # the paper's limit


def test_close_mid_run_leaves_a_zero_twist_last(robot_and_actuator):
    robot, act = robot_and_actuator()
    act.ask("reset 100 0 0")
    state(act.ask("apply 0.0 0.1"))
    assert act.ask("close")["closed"]
    wait_until(robot.last_is_zero, what="a zero Twist")
    assert any(t["v"] > 0 for t in robot.twists)  # it had been moving
    n = len(robot.twists)
    time.sleep(0.6)
    assert len(robot.drain()) == n and robot.last_is_zero()


def test_stale_odometry_stops_the_robot_within_the_watchdog_age(robot_and_actuator):
    robot, act = robot_and_actuator(odom_max_age_s=0.5)
    act.ask("reset 100 0 0")
    state(act.ask("apply 0.5 0.1"))
    act.send("apply 0.5 0.1 40")
    act.next()  # the first of these steps has started
    off = robot.send("odom off")
    assert off == {"odom": False}
    t_off = time.monotonic()
    error = act.next(where=lambda m: "error" in m)
    assert error["error"] == "OdometryStaleError" and "0.5" in error["message"]
    assert error["t"] - t_off < 0.5 + 0.5
    wait_until(robot.last_is_zero, what="a zero Twist")
    time.sleep(0.3)
    assert robot.last_is_zero()


def test_the_simulated_robot_publishes_clock_at_its_rate(ros2_process, ros2_node):
    """``sim_turtlebot.py --ros 2 --clock 4``: /clock at 4 × wall time, and the robot's odometry
    stamped on that clock (its node's use_sim_time)."""
    ns = f"t{next(_ns)}"
    ros2_process([sys.executable, str(SIM), "--ros", "2", "--ns", ns, "--clock", "4"],
                 "sim").wait_ready()
    probe = ros2_node("probe", json.dumps({"subscribe": [[f"/{ns}/odom",
                                                           "nav_msgs/Odometry"]]}))
    topic = f"/{ns}/odom"
    first = probe.wait_received(topic, 1)[0]
    while probe.received(topic)[-1]["t"] - first["t"] < 0.5:  # half a second of wall time
        probe.wait_received(topic, len(probe.received(topic)) + 1)
    last = probe.received(topic)[-1]

    def stamp(m: dict) -> float:
        return m["msg"]["header"]["stamp"]["sec"] + m["msg"]["header"]["stamp"]["nanosec"] * 1e-9

    assert 1.0 <= stamp(first) < 100.0  # the simulation's clock starts at 1 s, not wall time
    rate = (stamp(last) - stamp(first)) / (last["t"] - first["t"])
    assert rate == pytest.approx(4.0, rel=0.25)
