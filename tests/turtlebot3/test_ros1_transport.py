"""ROS 1 through the transport, against a real ``rosmaster --core`` on 127.0.0.1.

A Twist and an Odometry cross between this test process and a subprocess node; the ``ros1``
platform paces steps at ``dt_s`` on the wall clock and on ``/clock`` (``use_sim_time``), counting
overruns; no master and no rospy are each one sentence (exit 2, no traceback).
"""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
import xmlrpc.client
from pathlib import Path

import numpy as np
import pytest

from oslkit.interfaces import BuildContext
from oslkit_plugins.turtlebot3.ros import Ros1Platform, Ros1PlatformConfig
from oslkit.net import free_port


def lines_of(proc: subprocess.Popen) -> "queue.Queue[str]":
    """A queue that a thread fills with ``proc``'s stdout lines."""
    out: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        for line in proc.stdout:
            out.put(line.strip())

    threading.Thread(target=pump, daemon=True).start()
    return out


def next_line(out: "queue.Queue[str]", proc: subprocess.Popen, timeout: float = 20.0) -> str:
    try:
        return out.get(timeout=timeout)
    except queue.Empty:
        proc.kill()
        raise AssertionError(f"node said nothing in {timeout} s; stderr: "
                             f"{proc.communicate()[1][-3000:]}") from None


def wait_until(condition, timeout: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


def test_twist_out_odometry_back_through_a_subprocess_node(ros_transport, ros_node):
    """/cmd_vel (Twist) from this process → the echo node → /odom (Odometry) back here."""
    node = ros_node("echo")
    out = lines_of(node)
    assert next_line(out, node) == "READY"
    got: list = []
    odom = ros_transport.subscribe("/odom", "nav_msgs/Odometry", got.append)
    cmd = ros_transport.publisher("/cmd_vel", "geometry_msgs/Twist")
    wait_until(lambda: cmd.subscriber_count() > 0 and odom.publisher_count() > 0,
               what="the echo node's connections")
    Twist = ros_transport.message("geometry_msgs/Twist")
    for k in range(3):
        twist = Twist()
        twist.linear.x, twist.angular.z = 0.1 * (k + 1), -0.3
        cmd.publish(twist)
        wait_until(lambda: len(got) == k + 1, what=f"odometry {k + 1}")
    assert [round(m.twist.twist.linear.x, 6) for m in got] == [0.1, 0.2, 0.3]
    assert all(m.twist.twist.angular.z == pytest.approx(-0.3) for m in got)
    assert {(m.header.frame_id, m.child_frame_id) for m in got} == {("odom", "base_footprint")}
    assert all(m.header.stamp.to_sec() > 0 for m in got)
    cmd.close()
    odom.close()
    cmd.close()  # harmless twice


def test_a_message_published_right_before_close_is_delivered(ros_transport, ros_node):
    """flush() then close(): the last message reaches the subscriber every time. rospy's
    queued connection writes from its own thread, and unregistering right after a publish
    used to drop it (the actuator's final zero Twist; a CI run lost one under load)."""
    node = ros_node("echo")
    out = lines_of(node)
    assert next_line(out, node) == "READY"
    got: list = []
    odom = ros_transport.subscribe("/odom", "nav_msgs/Odometry", got.append)
    Twist = ros_transport.message("geometry_msgs/Twist")
    rounds = 12
    for k in range(rounds):
        cmd = ros_transport.publisher("/cmd_vel", "geometry_msgs/Twist", queue_size=1)
        wait_until(lambda: cmd.subscriber_count() > 0 and odom.publisher_count() > 0,
                   what="the echo node's connections")
        twist = Twist()
        twist.linear.x = float(k + 1)
        cmd.publish(twist)
        assert cmd.flush(2.0)
        cmd.close()
        assert cmd.flush(0.0)  # closed: nothing left to write
    wait_until(lambda: len(got) >= rounds, what=f"{rounds} echoes")
    assert sorted(round(m.twist.twist.linear.x) for m in got) == list(range(1, rounds + 1))
    odom.close()


def test_the_transport_names_messages_as_ros_does(ros_transport):
    assert ros_transport.message("geometry_msgs/msg/Twist") is \
        ros_transport.message("geometry_msgs/Twist")
    with pytest.raises(Exception, match="apt-get install python3-no-such-msgs"):
        ros_transport.message("no_such_msgs/Thing")
    with pytest.raises(Exception, match="package/Type"):
        ros_transport.message("Twist")


def make_platform(master, dt_s: float, **settings) -> Ros1Platform:
    config = Ros1PlatformConfig(master_uri=master.uri, **settings)
    return Ros1Platform(config, BuildContext(slot="platform", rng=np.random.default_rng(0),
                                             dt_s=dt_s))


def test_platform_paces_at_dt_on_the_wall_clock_and_counts_overruns(ros_master, ros_transport):
    """Wall clock (the process's node follows wall time): steps 0.1 s apart; a late step starts
    at once, is counted, and the schedule moves on from it."""
    platform = make_platform(ros_master, 0.1, use_sim_time=False)
    with platform:
        assert platform.transport.node_name == ros_transport.node_name  # one node per process
        platform.wait_for_step(0)
        t0 = time.monotonic()
        for step in (1, 2):
            platform.wait_for_step(step)
        assert 0.18 <= time.monotonic() - t0 < 0.35
        assert platform.time_s(2) == pytest.approx(0.2, abs=0.02)
        assert platform.overruns == 0
        time.sleep(0.35)                      # a slow decision: step 3 is late
        late = time.monotonic()
        platform.wait_for_step(3)
        assert time.monotonic() - late < 0.05  # no wait
        assert platform.overruns == platform.episode_overruns == 1
        assert platform.time_s(3) == pytest.approx(0.55, abs=0.05)
        platform.wait_for_step(4)             # one dt after the late step, not a catch-up burst
        assert platform.time_s(4) - platform.time_s(3) == pytest.approx(0.1, abs=0.02)
        platform.wait_for_step(0)             # a new episode: its own origin
        assert platform.time_s(0) == 0.0 and platform.episode_overruns == 0
    assert platform.overruns == 1


def test_sim_time_platform_follows_clock_and_waits_for_it(ros_master, ros_transport, ros_node):
    """use_sim_time: a subprocess's platform reads /clock, which this process publishes by hand;
    a step does not start before /clock reaches its time, and a /clock that stops is an error."""
    master = xmlrpc.client.ServerProxy(ros_master.uri)
    Clock = ros_transport.message("rosgraph_msgs/Clock")
    clock = ros_transport.publisher("/clock", Clock, queue_size=1)
    rospy_time = type(ros_transport.stamp())

    def publish(t_s: float) -> None:
        msg = Clock()
        msg.clock = rospy_time.from_sec(t_s)
        clock.publish(msg)

    try:
        node = ros_node("clock", "0.5", "3", "1.0")  # dt 0.5 s, steps 0..2, stall after 1 s
        out = lines_of(node)
        assert next_line(out, node) == "READY"
        wait_until(lambda: clock.subscriber_count() > 0, what="the clock node's subscription")
        publish(100.0)
        first = json.loads(next_line(out, node))
        assert first == {"step": 0, "time_s": 0.0, "now_s": 100.0}
        # step 1 is due at 100.5 on /clock: the node waits, whatever the wall clock does
        publish(100.25)
        with pytest.raises(queue.Empty):
            out.get(timeout=0.6)
        publish(100.5)
        second = json.loads(next_line(out, node))
        assert second["step"] == 1 and second["time_s"] == pytest.approx(0.5)
        assert second["now_s"] == pytest.approx(100.5)
        # /clock stops short of step 2 (due at 101.0): after clock_timeout_s, a clean error
        publish(100.75)
        stalled = json.loads(next_line(out, node))
        assert "stood still at 100.750 s" in stalled["stalled"] and "/clock" in stalled["stalled"]
        assert node.wait(timeout=20) == 0
    finally:
        clock.close()
        master.deleteParam("/oslkit_test", "/use_sim_time")  # the clock node set it


def test_platform_contract_on_a_real_master(ros_master, make_session):
    """The registered ros1 platform passes oslkit.testing.check_platform (its contract example
    is this process's own master)."""
    from oslkit import testing

    testing.check_component(make_session(), "platform", "ros1")


# ------------------------------------------------------------------ one sentence, exit 2
def cli(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "oslkit", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, encoding="utf-8", timeout=120)


def error_lines(proc: subprocess.CompletedProcess) -> list[str]:
    """The run's error lines (Hydra logs them; stdout and stderr), checked to be one, with exit
    status 2 and no traceback."""
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out[-3000:]
    assert "Traceback" not in out
    errors = [line for line in out.splitlines() if "ERROR" in line or "error:" in line]
    assert len(errors) == 1, out[-3000:]
    return errors


RUN = ["platform=ros1", "episode.trials=1", "output.records=false", "output.plot=false",
       "platform.connect_timeout_s=1"]


@pytest.mark.parametrize("where", ["environment", "config"])
def test_no_master_is_one_sentence_naming_ros_master_uri(ros1_installed, tmp_path, cache_dir,
                                                          where):
    uri = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    env = {**os.environ, "ROS_HOME": str(tmp_path / "ros"), "ROS_MASTER_URI": uri}
    args = [*RUN, f"cache_dir={cache_dir}"]
    if where == "config":
        env["ROS_MASTER_URI"] = "http://127.0.0.1:1"  # not used: config wins
        args.append(f"platform.master_uri={uri}")
    proc = cli(args, env, tmp_path)
    errors = error_lines(proc)
    assert f"no ROS master answered at {uri} (from " in errors[0]
    assert "ROS_MASTER_URI" in errors[0]
    assert ("from config" if where == "config" else "from ROS_MASTER_URI") in errors[0]


def test_rospy_missing_is_one_sentence_naming_the_install(tmp_path, cache_dir):
    """rospy made unimportable by a sitecustomize shim (as if ROS 1 were not installed)."""
    shim = tmp_path / "shim"
    shim.mkdir()
    (shim / "sitecustomize.py").write_text("import sys\nsys.modules['rospy'] = None\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [str(shim), os.environ.get("PYTHONPATH")]))}
    proc = cli([*RUN, f"cache_dir={cache_dir}"], env, tmp_path)
    errors = error_lines(proc)
    assert "platform=ros1 needs ROS 1 (rospy), which is not installed: apt-get install " \
           "python3-rospy" in errors[0]


def test_the_plugin_loads_without_importing_rospy():
    code = ("import sys\nfrom oslkit.plugins import make_plugin_manager\n"
            "from oslkit.registry import Registry\n"
            "r = Registry.from_plugin_manager(make_plugin_manager())\n"
            "r.get('platform', 'ros1')\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rospy', 'rosgraph', 'genpy')))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
