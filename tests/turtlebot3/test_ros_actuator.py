"""The ``turtlebot3`` actuator over a real rosmaster, driving a simulated Turtlebot3 node.

The simulated robot (sim_turtlebot.py, a subprocess) integrates ``/cmd_vel`` and publishes
``/odom`` at 30 Hz; it reports every Twist it receives on stdout, so each test asserts what
reached ``/cmd_vel``. Each test uses a namespace of its own, so a robot of an earlier test
cannot answer.
"""

from __future__ import annotations

import itertools
import json
import math
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import pytest

from oslkit import hookimpl
from oslkit.errors import ConfigError, TrialAborted
from oslkit.interfaces import BuildContext
from oslkit.types import Command, Outcome, RobotState
from oslkit_plugins.turtlebot3.ros_actuator import (OdometryStaleError, Turtlebot3Actuator,
                                                    Turtlebot3Config)
from oslkit_plugins.turtlebot3.unicycle import UnicycleActuator, UnicycleConfig
from oslkit_plugins.world import MapConfig, MapWorld, SimPlatform

SIM = Path(__file__).with_name("sim_turtlebot.py")
DT_S = 0.5
_ns = itertools.count()


def arena_world() -> MapWorld:
    ctx = BuildContext(slot="world", rng=np.random.default_rng(0), dt_s=DT_S)
    return MapWorld(MapConfig(x_max=820, y_min=-165, y_max=165, source_x=60, source_y=0), ctx)


class SimRobot:
    """The simulated Turtlebot3 subprocess and what it said (Twists received, in order)."""

    def __init__(self, proc: subprocess.Popen, ns: str) -> None:
        self.proc, self.ns = proc, ns
        self.twists: list[dict] = []
        self.events: queue.Queue[dict] = queue.Queue()
        self.ready = threading.Event()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            line = line.strip()
            if line == "READY":
                self.ready.set()
            elif line.startswith("{"):
                msg = json.loads(line)
                if "v" in msg:
                    self.twists.append(msg)
                else:
                    self.events.put(msg)

    def send(self, line: str) -> dict:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.events.get(timeout=10)


def wait_until(condition: Callable[[], bool], timeout: float = 15.0, what: str = "it") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


@pytest.fixture
def sim_robot(ros_master) -> Iterator[Callable[..., SimRobot]]:
    """``sim_robot(*args)`` → a running simulated Turtlebot3 in a namespace of its own."""
    robots: list[SimRobot] = []

    def _start(*args: str) -> SimRobot:
        ns = f"t{next(_ns)}"
        env = ros_master.env()
        env["PYTHONUNBUFFERED"] = "1"
        proc = subprocess.Popen([sys.executable, str(SIM), "--ns", ns, *args], env=env,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, bufsize=1)
        robot = SimRobot(proc, ns)
        robots.append(robot)
        if not robot.ready.wait(30):
            proc.kill()
            raise AssertionError(f"the simulated robot did not start: {proc.communicate()[1]}")
        return robot

    yield _start
    for robot in robots:
        if robot.proc.poll() is None:
            robot.proc.terminate()
        try:
            robot.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            robot.proc.kill()
            robot.proc.communicate()


@pytest.fixture
def build_actuator(ros_master) -> Iterator[Callable[..., Turtlebot3Actuator]]:
    """``build_actuator(ns, **settings)`` → a turtlebot3 actuator on a ros1 platform (wall
    clock) on the test master; closed on teardown."""
    from oslkit_plugins.turtlebot3.ros import Ros1Platform, Ros1PlatformConfig

    built: list[Turtlebot3Actuator] = []
    platform = Ros1Platform(Ros1PlatformConfig(master_uri=ros_master.uri, ros_ip="127.0.0.1",
                                               node_name="oslkit_test", use_sim_time=False),
                            BuildContext(slot="platform", rng=np.random.default_rng(0),
                                         dt_s=DT_S))
    platform.connect()

    def _build(ns: str, **settings) -> Turtlebot3Actuator:
        ctx = BuildContext(slot="actuator", rng=np.random.default_rng(0), dt_s=DT_S,
                           components={"world": arena_world(), "platform": platform})
        act = Turtlebot3Actuator(Turtlebot3Config(robots=[ns], **settings), ctx)
        built.append(act)
        return act

    yield _build
    for act in built:
        act.close()


def one(heading: float, speed: float) -> Command:
    return Command(np.array([heading]), np.array([speed]))


def last_is_zero(robot: SimRobot) -> bool:
    return bool(robot.twists) and robot.twists[-1]["v"] == 0.0 and robot.twists[-1]["w"] == 0.0


def stopped_after_driving(robot: SimRobot) -> bool:
    """The base's latest Twist is a zero one, and it had been driven before it (a stop, not
    the zero Twists of a reset: ROS 1's TCP keeps their order)."""
    twists = list(robot.twists)
    return (bool(twists) and twists[-1]["v"] == 0.0 and twists[-1]["w"] == 0.0
            and any(t["v"] != 0.0 or t["w"] != 0.0 for t in twists))


def stops_in_time(robot: SimRobot, timeout_s: float = 10.0) -> bool:
    """Whether the base is stopped after driving within ``timeout_s`` (generous: a zero Twist
    that was sent arrives in milliseconds; one that was not never does)."""
    try:
        wait_until(lambda: stopped_after_driving(robot), timeout=timeout_s)
    except AssertionError:
        return False
    return True


# ------------------------------------------------------------------ without ROS
def test_limits_beyond_the_burgers_are_rejected():
    with pytest.raises(ValueError, match="0.22"):
        Turtlebot3Config(max_linear_speed_mps=0.3)
    with pytest.raises(ValueError, match="2.84"):
        Turtlebot3Config(max_angular_speed_radps=3.0)
    with pytest.raises(ValueError, match="pose_type"):
        Turtlebot3Config(pose_type="geometry_msgs/Twist")


def test_needs_the_ros1_platform():
    ctx0 = BuildContext(slot="platform", rng=np.random.default_rng(0), dt_s=DT_S)
    ctx = BuildContext(slot="actuator", rng=np.random.default_rng(0), dt_s=DT_S,
                       components={"world": arena_world(), "platform": SimPlatform(None, ctx0)})
    with pytest.raises(ConfigError, match="needs platform=ros1"):
        Turtlebot3Actuator(Turtlebot3Config(), ctx)


def test_predict_is_the_unicycles_controller():
    """predict() runs unicycle's maths, at the actuator's control rate."""
    class Fake:
        transport = object()

    world = arena_world()
    ctx = BuildContext(slot="actuator", rng=np.random.default_rng(0), dt_s=DT_S,
                       components={"world": world, "platform": Fake()})
    act = Turtlebot3Actuator(Turtlebot3Config(control_rate_hz=10.0), ctx)
    uni = UnicycleActuator(UnicycleConfig(substeps=5), ctx)
    state = RobotState(np.array([[100.0, 0.0], [200.0, 50.0]]), np.array([0.0, 2.0]))
    cmd = Command(np.array([1.5, -2.0]), np.array([0.1, 0.08]))
    a, b = act.predict(state, cmd, steps=4), uni.predict(state, cmd, steps=4)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.heading_rad, b.heading_rad)


# ------------------------------------------------------------------ over a real master
def test_turns_toward_the_commanded_heading_within_the_turn_limit(sim_robot, build_actuator):
    robot = sim_robot()
    act = build_actuator(robot.ns)
    s0 = act.reset(np.array([[100.0, 0.0]]), np.array([0.0]))
    assert np.allclose(s0.position, [[100.0, 0.0]]) and np.allclose(s0.heading_rad, 0.0)
    t0 = time.monotonic()
    headings = [0.0]
    for _ in range(4):
        s = act.apply(one(math.pi / 2, 0.1), np.array([0]))
        headings.append(float(s.heading_rad[0]))
    elapsed = time.monotonic() - t0
    assert all(b >= a - 1e-3 for a, b in zip(headings, headings[1:])), headings  # toward +π/2
    assert 0.3 < headings[-1] <= 0.3 * elapsed + 0.05  # turning, at ≤ 0.3 rad/s
    assert s.position[0, 0] > 100.0 + 5 and s.position[0, 1] > 0.5  # moving on an arc, to +y


def test_state_follows_odometry_in_arena_coordinates(sim_robot, build_actuator, ros_transport):
    """The robot's odometry starts at (1, 2) m facing +y; the trial says it stands at
    (300, -50) cm facing +x: driving straight ahead moves it along +x in the arena."""
    robot = sim_robot("--pose", "1.0", "2.0", str(math.pi / 2))
    odom: list = []
    sub = ros_transport.subscribe(f"/{robot.ns}/odom", "nav_msgs/Odometry", odom.append)
    act = build_actuator(robot.ns)
    act.reset(np.array([[300.0, -50.0]]), np.array([0.0]))
    for _ in range(3):
        act.apply(one(0.0, 0.2), np.array([0]))
    act.stop_robots()
    wait_until(lambda: last_is_zero(robot), what="the zero Twist")
    time.sleep(0.2)  # odometry of the stopped robot
    n = len(odom)
    wait_until(lambda: len(odom) > n + 3, what="odometry")
    p = odom[-1].pose.pose
    sub.close()
    dx_m, dy_m = p.position.x - 1.0, p.position.y - 2.0
    assert dy_m > 0.2 and abs(dx_m) < 0.01  # in the odometry frame it drove along +y
    state = act.state
    assert state.position[0] == pytest.approx([300.0 + dy_m * 100, -50.0 - dx_m * 100], abs=0.5)
    assert state.heading_rad[0] == pytest.approx(0.0, abs=0.01)


def test_twist_never_exceeds_the_limits(sim_robot, build_actuator):
    robot = sim_robot()
    act = build_actuator(robot.ns, max_angular_speed_radps=0.3, heading_gain_per_s=50.0)
    act.reset(np.array([[100.0, 0.0]]), np.array([0.0]))
    for heading in (math.pi - 0.01, -2.0, 2.5):
        act.apply(one(heading, 5.0), np.array([0]))  # far too fast, far off
    wait_until(lambda: len(robot.twists) >= 15, what="the Twists")
    assert max(abs(t["v"]) for t in robot.twists) == pytest.approx(0.22)
    assert max(abs(t["w"]) for t in robot.twists) == pytest.approx(0.3)


def test_stale_odometry_stops_the_robot_within_the_watchdog_age(sim_robot, build_actuator):
    robot = sim_robot()
    act = build_actuator(robot.ns, odom_max_age_s=0.5)
    act.reset(np.array([[100.0, 0.0]]), np.array([0.0]))
    act.apply(one(0.5, 0.1), np.array([0]))
    off = {}
    threading.Timer(0.2, lambda: off.update(robot.send("odom off"), t=time.monotonic())).start()
    with pytest.raises(OdometryStaleError, match="0.5"):
        for _ in range(40):
            act.apply(one(0.5, 0.1), np.array([0]))
    stopped = time.monotonic()
    assert off and stopped - off["t"] < 0.5 + 0.3
    wait_until(lambda: last_is_zero(robot), what="a zero Twist")
    time.sleep(0.3)
    assert last_is_zero(robot)


def test_close_mid_run_leaves_a_zero_twist_last(sim_robot, build_actuator):
    robot = sim_robot()
    act = build_actuator(robot.ns)
    act.reset(np.array([[100.0, 0.0]]), np.array([0.0]))
    act.apply(one(0.0, 0.1), np.array([0]))
    act.close()
    wait_until(lambda: last_is_zero(robot), what="a zero Twist")
    n = len(robot.twists)
    time.sleep(0.6)
    assert len(robot.twists) == n and last_is_zero(robot)


def test_an_exception_mid_step_leaves_a_zero_twist_last(sim_robot, build_actuator, monkeypatch):
    robot = sim_robot()
    act = build_actuator(robot.ns)
    act.reset(np.array([[100.0, 0.0]]), np.array([0.0]))
    calls = itertools.count()
    real = act.transport.sleep_until

    def interrupted(t_s: float, **kw) -> None:
        if next(calls) == 2:
            raise KeyboardInterrupt
        real(t_s, **kw)

    monkeypatch.setattr(act.transport, "sleep_until", interrupted)
    with pytest.raises(KeyboardInterrupt):
        act.apply(one(1.0, 0.1), np.array([0]))
    wait_until(lambda: last_is_zero(robot), what="a zero Twist")
    assert any(t["v"] > 0 for t in robot.twists)  # it had been moving
    n = len(robot.twists)
    time.sleep(0.6)
    assert last_is_zero(robot) and all(t["v"] == 0 for t in robot.twists[n - 1:])


def test_no_command_for_a_while_stops_the_robot(sim_robot, build_actuator):
    """After the last step of an episode (or while the loop is busy) the base would keep its
    last velocity: the watchdog sends a zero Twist after command_timeout_s."""
    robot = sim_robot()
    act = build_actuator(robot.ns, command_timeout_s=0.3)
    act.reset(np.array([[100.0, 0.0]]), np.array([0.0]))
    act.apply(one(0.0, 0.1), np.array([0]))
    done = time.monotonic()
    wait_until(lambda: last_is_zero(robot), timeout=5, what="a zero Twist")
    assert time.monotonic() - done < 0.3 + 0.3


# ------------------------------------------------------------------ between and during trials
class Keys:
    """The operator's keyboard as a pipe: ``press("a")`` types a line."""

    def __init__(self) -> None:
        import os

        from oslkit_plugins.turtlebot3.operator import OperatorConsole

        r, w = os.pipe()
        self._w = os.fdopen(w, "w", buffering=1)
        self.said: list[str] = []

        class Out:
            def write(inner, text: str) -> None:
                self.said.append(text)

            def flush(inner) -> None:
                pass

        self.console = OperatorConsole(os.fdopen(r), Out()).start()

    def press(self, key: str = "") -> None:
        self._w.write(key + "\n")


def test_return_to_start_drives_to_the_next_start_and_faces_its_heading(sim_robot,
                                                                       build_actuator):
    robot = sim_robot()
    act = build_actuator(robot.ns, return_to_start=True, return_speed_mps=0.2,
                         heading_gain_per_s=4.0, max_angular_speed_radps=1.5)
    act.reset(np.array([[300.0, 0.0]]), np.array([math.pi]))  # trusted: the first start
    for _ in range(3):
        act.apply(one(math.pi / 2, 0.15), np.array([0]))
    goal, heading = np.array([[320.0, -20.0]]), np.array([math.pi])
    s = act.reset(goal, heading)
    assert np.hypot(*(s.position[0] - goal[0])) <= 5 + 1  # within return_tolerance_m (5 cm)
    assert abs(math.remainder(s.heading_rad[0] - math.pi, 2 * math.pi)) <= math.radians(5) + 0.02
    wait_until(lambda: last_is_zero(robot), what="a zero Twist after the drive")
    # the arena frame kept counting from the first start (no re-anchoring at the goal)
    assert not np.allclose(s.position, goal)


# ------------------------------------------------------------------ a trial's end, in a run
class EStop:
    """A veto that ends the trial at step ``step`` with the geofence's exception and outcome
    (the geofence's own trigger depends on where the policy heads; the path is the same)."""

    def __init__(self, step: int) -> None:
        self.step = step

    @hookimpl
    def override_command(self, observation, command):
        if observation.step == self.step:
            raise TrialAborted("e-stop (the test's): stopped", outcome=Outcome.OUT_OF_BOUNDS)
        return None


class StopWitness:
    """Looks at the base where the run is about to hear of a trial's end: outermost around
    the veto (``tryfirst`` wrapper: the loop gets the exception right after it), and in
    ``on_episode_end`` where the recorders write the trial (the loop's own stop comes after
    every observer)."""

    def __init__(self, robot: SimRobot) -> None:
        self.robot = robot
        self.at_veto: bool | None = None
        self.at_episode_end: bool | None = None

    @hookimpl(wrapper=True, tryfirst=True)
    def override_command(self, observation, command):
        try:
            return (yield)
        except TrialAborted:
            self.at_veto = stops_in_time(self.robot)
            raise

    @hookimpl
    def on_episode_end(self, results):
        self.at_episode_end = stops_in_time(self.robot)


def robot_session(make_session, ros_master, robot: SimRobot, *overrides: str):
    """A Session on the simulated wind tunnel (its simulated sensors) whose actuator is the
    ``turtlebot3`` driving ``robot`` over the ros1 platform, on the wall clock; one trial. The
    watchdog's command timeout is far off, so that its own zero Twist cannot stand in for the
    stop under test."""
    return make_session(
        "platform=ros1", f"platform.master_uri={ros_master.uri}", "platform.ros_ip=127.0.0.1",
        "platform.use_sim_time=false", "platform.node_name=oslkit_test",
        "actuator=turtlebot3", f"actuator.robots=[{robot.ns}]", "actuator.command_timeout_s=60",
        "dt_s=0.2", "episode.trials=1", "episode.batch_size=1", "episode.start.mode=fixed",
        "episode.start.positions=[[150,0]]", *overrides)


def test_a_veto_stops_the_robot_before_the_loop_hears_of_it(make_session, ros_master,
                                                             sim_robot):
    """Issue 20: after a geofence stop the base drove on with its last Twist until the loop had
    done the trial's bookkeeping and its observers (168 ms on a busy machine, 27 cm at 20x
    /clock): the zero Twist must be on its way when the veto's exception leaves the hook."""
    robot = sim_robot()
    session = robot_session(make_session, ros_master, robot, "episode.time_limit_s=30")
    witness = StopWitness(robot)
    session.pm.register(EStop(step=3))
    session.pm.register(witness)
    results = session.run_trials()
    assert [r.outcome for r in results] == [Outcome.OUT_OF_BOUNDS], results
    assert results[0].steps == 3 and "e-stop" in results[0].reason
    assert witness.at_veto is True, "no zero Twist reached the base before the loop had the veto"


def test_an_episode_that_ends_stops_the_robot_ahead_of_its_recorders(make_session, ros_master,
                                                                     sim_robot):
    robot = sim_robot()
    session = robot_session(make_session, ros_master, robot, "episode.time_limit_s=0.8")
    witness = StopWitness(robot)
    session.pm.register(witness)
    results = session.run_trials()
    assert [r.outcome for r in results] == [Outcome.TIMEOUT], results
    assert witness.at_veto is None
    assert witness.at_episode_end is True, "the robot drove on while the trial was recorded"


def test_return_to_start_from_the_margin_turns_on_the_spot_before_it_drives(
        sim_robot, build_actuator, ros_transport):
    """Issue 20: a geofenced trial ends at the margin, facing the wall; a drive to the next
    start that turns as it goes bends toward the wall (and crossed it). The robot stands 20 cm
    from the +y wall facing it, the next start is behind it and a little to its left (94° off):
    it must turn on the spot, then drive, never nearer the wall. The base's odometry frame is
    the arena's (in metres), so /odom is where it truly is."""
    robot = sim_robot("--pose", "3.0", "1.45", str(math.pi / 2))
    ys: list[float] = []
    sub = ros_transport.subscribe(f"/{robot.ns}/odom", "nav_msgs/Odometry",
                                  lambda msg: ys.append(msg.pose.pose.position.y))
    act = build_actuator(robot.ns, return_to_start=True, return_speed_mps=0.2,
                         heading_gain_per_s=4.0, max_angular_speed_radps=1.0)
    act.reset(np.array([[300.0, 145.0]]), np.array([math.pi / 2]))  # the first start: trusted
    wait_until(lambda: len(ys) > 3, what="the test's own /odom")
    goal = np.array([[230.0, 140.0]])
    s = act.reset(goal, np.array([math.pi]))
    sub.close()
    assert np.hypot(*(s.position[0] - goal[0])) <= 5 + 1  # within return_tolerance_m (5 cm)
    # on the spot, then along the straight line away from the wall: never closer than at the
    # start (within 5 mm: a sub-step that a busy machine delays at the end of the turn)
    assert max(ys) <= 1.45 + 0.005, f"the drive came {(max(ys) - 1.45) * 100:.1f} cm closer " \
                                    f"to the wall"


def test_the_prompt_waits_for_enter_and_names_the_start(sim_robot, build_actuator):
    robot = sim_robot()
    keys = Keys()
    act = build_actuator(robot.ns, prompt=True,
                         starts=[{"name": "S1", "position": [640.0, 0.0]}])
    import oslkit_plugins.turtlebot3.operator as operator

    operator._CONSOLE, saved = keys.console, operator._CONSOLE
    try:
        done = threading.Event()
        threading.Thread(target=lambda: (act.reset(np.array([[640.0, 0.0]]), np.array([math.pi])),
                                         done.set()), daemon=True).start()
        wait_until(lambda: keys.said, what="the prompt")
        assert "S1 = (6.40, 0.00) m facing 180°" in keys.said[-1]
        assert not done.wait(0.3)  # it waits for the operator
        keys.press()
        assert done.wait(10)
    finally:
        operator._CONSOLE = saved


def test_the_abort_key_ends_the_trial_and_q_stops_the_run(sim_robot, build_actuator):
    from oslkit.errors import TrialAborted
    import oslkit_plugins.turtlebot3.operator as operator

    robot = sim_robot()
    keys = Keys()
    operator._CONSOLE, saved = keys.console, operator._CONSOLE
    try:
        act = build_actuator(robot.ns, operator_keys=True)
        act.reset(np.array([[300.0, 0.0]]), np.array([0.0]))
        act.apply(one(0.0, 0.1), np.array([0]))
        keys.press("a")
        with pytest.raises(TrialAborted, match="operator aborted"):
            for _ in range(20):
                act.apply(one(0.0, 0.1), np.array([0]))
        wait_until(lambda: last_is_zero(robot), what="a zero Twist")
        act.reset(np.array([[300.0, 0.0]]), np.array([0.0]))
        keys.press("q")
        with pytest.raises(KeyboardInterrupt):
            for _ in range(20):
                act.apply(one(0.0, 0.1), np.array([0]))
        wait_until(lambda: last_is_zero(robot), what="a zero Twist")
    finally:
        operator._CONSOLE = saved


def test_hold_keeps_driving_while_the_loop_decides_then_stops(sim_robot, build_actuator):
    robot = sim_robot()
    act = build_actuator(robot.ns, while_deciding="hold", command_timeout_s=0.2, max_hold_s=1.0)
    act.reset(np.array([[300.0, 0.0]]), np.array([0.0]))
    act.apply(one(0.0, 0.1), np.array([0]))
    done = time.monotonic()
    n = len(robot.twists)
    time.sleep(0.6)  # a slow decision: past command_timeout_s, within max_hold_s
    held = robot.twists[n:]
    assert held and all(t["v"] > 0 for t in held)
    wait_until(lambda: last_is_zero(robot), timeout=5, what="the stop after max_hold_s")
    # max_hold_s counts from the last Twist of the step, one control period (0.1 s) before
    # apply() returned
    assert time.monotonic() - done >= 1.0 - 0.1 - 0.05


def test_a_sensor_going_quiet_stops_the_robot_at_once_and_aborts_the_trial(sim_robot,
                                                                          build_actuator):
    """The watchdog asks the run's real sensors (stale_reason) between steps, too."""
    from oslkit.errors import TrialAborted

    class QuietSensor:
        reason = None

        def stale_reason(self):
            return self.reason

    robot = sim_robot()
    sensor = QuietSensor()
    act = build_actuator(robot.ns)
    act._watched = [sensor]  # what a run's context gives it: its sensors built before it
    act.reset(np.array([[300.0, 0.0]]), np.array([0.0]))
    act.apply(one(0.0, 0.1), np.array([0]))
    threading.Timer(0.2, lambda: setattr(sensor, "reason", "the MQ-3 on topic /oslkit/gas "
                                         "went quiet")).start()
    t0 = time.monotonic()
    with pytest.raises(TrialAborted, match="MQ-3 on topic /oslkit/gas went quiet; the robot "
                                           "was stopped"):
        for _ in range(40):
            act.apply(one(0.0, 0.1), np.array([0]))
    assert time.monotonic() - t0 < 0.2 + 0.3
    wait_until(lambda: last_is_zero(robot), what="a zero Twist")
