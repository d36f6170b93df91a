"""ROS 2 through the transport: real rclpy nodes (the ``ros2`` extra's Jazzy wheels), each
test in a domain of its own on localhost, every node a subprocess (ros2_fixtures.py says why).

A Twist and an Odometry cross between two nodes; the ``ros2`` platform paces steps at ``dt_s``
on the wall clock and on ``/clock`` (``use_sim_time``, a node parameter in ROS 2), counts
overruns and passes the platform contract; no rclpy, and ROS 1 and ROS 2 in one process, are
each one sentence (exit 2); the version setting is checked; loading oslkit imports no rclpy.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from oslkit.errors import ConfigError
from oslkit_plugins.turtlebot3.ros import RosPlatformConfig

TWIST, ODOMETRY, CLOCK = "geometry_msgs/Twist", "nav_msgs/Odometry", "rosgraph_msgs/Clock"


def probe_spec(subscribe=(), publish=()) -> str:
    return json.dumps({"subscribe": [list(s) for s in subscribe],
                       "publish": [list(p) for p in publish]})


def wait_counts(node, want, timeout_s: float = 30.0) -> dict:
    """Ask a probe for its connection counts until ``want(counts)``."""
    import time

    deadline = time.monotonic() + timeout_s
    while True:
        counts = node.ask("count")
        if want(counts):
            return counts
        assert time.monotonic() < deadline, f"the probe's connections stayed {counts}"
        time.sleep(0.05)


def test_twist_out_odometry_back_between_two_nodes(ros2_node):
    """/cmd_vel (Twist) from one node → the echo node → /odom (Odometry) back."""
    echo = ros2_node("echo")
    probe = ros2_node("probe", probe_spec([("/odom", ODOMETRY)], [("/cmd_vel", TWIST)]))
    wait_counts(probe, lambda c: c["subscribers"]["/cmd_vel"] > 0
                and c["publishers"]["/odom"] > 0)
    for k in range(3):
        twist = {"linear": {"x": 0.1 * (k + 1)}, "angular": {"z": -0.3}}
        assert probe.ask(f"pub /cmd_vel {json.dumps(twist)}")["sent"] == "/cmd_vel"
        probe.wait_received("/odom", k + 1)
    got = [m["msg"] for m in probe.received("/odom")]
    assert [round(m["twist"]["twist"]["linear"]["x"], 6) for m in got] == [0.1, 0.2, 0.3]
    assert all(m["twist"]["twist"]["angular"]["z"] == pytest.approx(-0.3) for m in got)
    assert {(m["header"]["frame_id"], m["child_frame_id"]) for m in got} == \
        {("odom", "base_footprint")}
    assert all(m["header"]["stamp"]["sec"] > 0 for m in got)
    echo.check_running()


def test_platform_paces_at_dt_on_the_wall_clock_and_counts_overruns(ros2_node):
    """As ROS 1's: steps 0.1 s apart; a late step starts at once, is counted, and the schedule
    moves on from it; disconnecting twice is harmless."""
    out = ros2_node("wall").next()
    assert out["transport"] == "Ros2Transport"
    assert 0.18 <= out["two_steps_s"] < 0.35
    assert out["time_s_2"] == pytest.approx(0.2, abs=0.02)
    assert out["overruns_before"] == 0
    assert out["late_wait_s"] < 0.05
    assert out["overruns"] == out["episode_overruns"] == 1
    assert out["time_s_3"] == pytest.approx(out["time_s_3_expected"], abs=0.03)  # ≈ 0.55
    assert out["time_s_4"] - out["time_s_3"] == pytest.approx(0.1, abs=0.02)
    assert out["new_episode"] == [0.0, 0]
    assert out["connected_after"] is False


def test_sim_time_platform_follows_clock_and_waits_for_it(ros2_node):
    """use_sim_time (the platform node's parameter): its clock is /clock, which another node
    publishes by hand; a step does not start before /clock reaches its time, and a /clock that
    stops is an error."""
    clock = ros2_node("probe", probe_spec(publish=[("/clock", CLOCK)]))
    node = ros2_node("clock", "0.5", "3", "1.0")  # dt 0.5 s, steps 0..2, stall after 1 s
    wait_counts(clock, lambda c: c["subscribers"]["/clock"] > 0)

    def publish(t_s: float) -> None:
        sec = int(t_s)
        clock.ask(f"pub /clock {json.dumps({'clock': {'sec': sec, 'nanosec': round((t_s - sec) * 1e9)}})}")

    publish(100.0)
    node.send("start")
    for _ in range(5):  # a first sample may cross discovery in flight: publish it again
        try:
            first = node.next(timeout_s=0.2)
            break
        except AssertionError:
            publish(100.0)
    else:
        first = node.next()
    assert first == {"step": 0, "time_s": 0.0, "now_s": 100.0}
    # step 1 is due at 100.5 on /clock: the node waits, whatever the wall clock does
    publish(100.25)
    with pytest.raises(AssertionError, match="said nothing"):
        node.next(timeout_s=0.6)
    publish(100.5)
    second = node.next()
    assert second["step"] == 1 and second["time_s"] == pytest.approx(0.5)
    assert second["now_s"] == pytest.approx(100.5)
    # /clock stops short of step 2 (due at 101.0): after clock_timeout_s, a clean error
    publish(100.75)
    stalled = node.next()["stalled"]
    assert "stood still at 100.750 s" in stalled and "/clock" in stalled
    assert node.proc.wait(timeout=20) == 0


def test_platform_contract_and_message_names(ros2_node):
    """platform=ros2, built by a Session, passes oslkit.testing.check_platform; message types
    are named as ROS names them (both spellings), and a missing package is one sentence
    naming the wheel."""
    out = ros2_node("contract").next()
    assert out["platform"] == ["RosPlatform", 2, "Ros2Transport"]
    assert out["contract"] == "ok" and out["msg_spelling"] is True
    assert "pip install ros-jazzy-no-such-msgs" in out["no_such_msgs/Thing"]
    assert "package/Type" in out["Twist"]
    assert out["stamp_s"] == 12.5


# ------------------------------------------------------------------ without a ROS graph
def test_version_must_be_1_or_2_and_settings_belong_to_their_version():
    assert RosPlatformConfig().version == 1
    with pytest.raises(ConfigError, match=r"platform.version must be 1 \(ROS 1\) or 2 "
                                          r"\(ROS 2\), got 3"):
        RosPlatformConfig(version=3)
    with pytest.raises(ConfigError, match="platform.master_uri is a ROS 1 setting, but "
                                          "platform.version is 2"):
        RosPlatformConfig(version=2, master_uri="http://robot:11311")
    with pytest.raises(ConfigError, match="platform.ros_domain_id is a ROS 2 setting"):
        RosPlatformConfig(ros_domain_id=7)
    with pytest.raises(ConfigError, match="ros_domain_id must be in 0…232"):
        RosPlatformConfig(version=2, ros_domain_id=300)
    with pytest.raises(ConfigError, match="qos_reliability must be reliable or best_effort"):
        RosPlatformConfig(version=2, qos_reliability="sometimes")


def test_platform_ros2_and_platform_ros_version_2_are_one_platform(make_session):
    """Both spellings build the version-agnostic platform on ROS 2 (no node is started)."""
    for overrides in (["platform=ros2"], ["platform=ros", "platform.version=2"]):
        platform = make_session(*overrides, "platform.ros_domain_id=42",
                                "platform.best_effort_topics=[/scan]").build("platform")
        assert (type(platform).__name__, platform.version) == ("RosPlatform", 2)
        settings = platform.transport.settings
        assert (type(platform.transport).__name__, settings.ros_domain_id,
                settings.best_effort_topics) == ("Ros2Transport", 42, ["/scan"])
    ros1 = make_session("platform=ros").build("platform")
    assert (ros1.version, type(ros1.transport).__name__) == (1, "Ros1Transport")


def test_discovery_settings_become_the_middlewares_environment():
    from oslkit_plugins.turtlebot3.ros.ros2 import discovery_environment

    assert discovery_environment(None) == {}
    local = discovery_environment(True, {})
    assert local["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # Iron, Jazzy
    assert local.get("ROS_LOCALHOST_ONLY", "1") == "1"             # Humble
    network = discovery_environment(False, {"ROS_LOCALHOST_ONLY": "1"})
    assert network == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_LOCALHOST_ONLY": "0"}


# ------------------------------------------------------------------ one sentence, exit 2
def cli(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "oslkit", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, encoding="utf-8", timeout=120)


def test_rclpy_missing_is_one_sentence_naming_the_install(tmp_path, cache_dir):
    """rclpy made unimportable by a sitecustomize shim (as if ROS 2 were not installed)."""
    shim = tmp_path / "shim"
    shim.mkdir()
    (shim / "sitecustomize.py").write_text("import sys\nsys.modules['rclpy'] = None\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        filter(None, [str(shim), os.environ.get("PYTHONPATH")]))}
    proc = cli(["platform=ros2", "episode.trials=1", "output.records=false",
                "output.plot=false", f"cache_dir={cache_dir}"], env, tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out[-3000:]
    assert "Traceback" not in out
    errors = [line for line in out.splitlines() if "ERROR" in line or "error:" in line]
    assert len(errors) == 1, out[-3000:]
    assert "platform=ros2 needs ROS 2 (rclpy), which is not installed: pip install " \
           "'oslkit[ros2]'" in errors[0]


def test_ros1_and_ros2_in_one_process_is_one_sentence(ros1_installed, ros2_installed):
    """Their message packages share names: whichever loads second refuses, naming why."""
    code = ("from oslkit_plugins.turtlebot3.ros.loader import load_rclpy, load_rospy, "
            "RosVersionConflictError\n"
            "load_{first}('first')\n"
            "try:\n    load_{second}('platform=ros{n}')\n"
            "except RosVersionConflictError as exc:\n    print(exc)\n")
    for first, second, n in (("rospy", "rclpy", 2), ("rclpy", "rospy", 1)):
        proc = subprocess.run([sys.executable, "-c", code.format(first=first, second=second,
                                                                 n=n)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert f"platform=ros{n} needs ROS {n}, but this Python process has already loaded " \
               f"ROS {3 - n}" in proc.stdout
        assert "cannot share one process" in proc.stdout


def test_the_plugin_loads_without_importing_rclpy():
    code = ("import sys\nfrom oslkit.plugins import make_plugin_manager\n"
            "from oslkit.registry import Registry\n"
            "r = Registry.from_plugin_manager(make_plugin_manager())\n"
            "r.get('platform', 'ros')\n"
            "import oslkit_plugins.turtlebot3.ros.ros2\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rospy', 'geometry_msgs', 'std_msgs')))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
