"""Serial bytes → the robot-side node → ROS topics → ``mq3_ros``/``windsonic_ros``, over a real
rosmaster: the node (a subprocess) reads two socat pseudo-terminals that the test writes
WindSonic and MQ-3 frames into, good and bad; the PC-side sensors are built in a Session with
``platform=ros1``; the node's dead-man stops the base when commands stop."""

from __future__ import annotations

import ast
import math
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from oslkit.errors import ConfigError
from oslkit.types import RobotState
from oslkit_plugins.turtlebot3.protocols import encode_mq3, encode_windsonic

from sensor_node_rig import (NODE, SensorNodeProcess, TopicRecorder, diagnostic_values,
                             wait_until)
from serial_rig import TIMEOUT_S

DEADMAN_S = 0.5
LAUNCH = NODE.with_name("oslkit_sensors.launch")


def _bad_checksum(frame: bytes) -> bytes:
    """``frame`` with its checksum's last hex digit changed."""
    body, end = frame[:-3], frame[-3:]
    return body + (b"0" if end[:1] != b"0" else b"1") + end[1:]


WIND_STREAM = [
    encode_windsonic(90, 2.0),                     # good: from the mark's right
    _bad_checksum(encode_windsonic(45, 9.0)),      # checksum
    b"\x00\xffline noise\r\n",                     # garbage
    encode_windsonic(10, 8.0, status="01"),        # an axis failed: status
    encode_windsonic(180, 1.0),                    # good: from behind
]
GAS_STREAM = [
    encode_mq3(1, 300),                            # good
    _bad_checksum(encode_mq3(2, 999)),             # checksum
    b"garbage garbage\r\n",                        # garbage
    encode_mq3(3, 999, status=2),                  # ADC at a rail: device error
    encode_mq3(5, 250),                            # good (seq 4 lost: a gap)
]


@pytest.fixture
def diagnostics_msgs(ros1_installed):
    """Skips, with the install command, where diagnostic_msgs is not installed."""
    from oslkit.extras import MissingDependencyError
    from oslkit_plugins.turtlebot3.ros.loader import load_message

    try:
        load_message("diagnostic_msgs/DiagnosticArray", by="the sensor-node tests")
    except MissingDependencyError as exc:
        pytest.skip(str(exc))


@pytest.fixture
def chain(ros_master, ros_transport, diagnostics_msgs, pty_pair, tmp_path):
    """The node on two fresh pty pairs, and recorders of its topics (all stopped at the end)."""
    wind_pty, gas_pty = pty_pair("windsonic"), pty_pair("mq3")
    node = SensorNodeProcess(ros_master, "oslkit_sensors_test", tmp_path / "node.log",
                             windsonic_port=wind_pty.port, mq3_port=gas_pty.port,
                             deadman_timeout_s=DEADMAN_S, diagnostics_period_s=0.1)
    recorders = {
        "wind": TopicRecorder(ros_transport, "/oslkit/wind", "geometry_msgs/Vector3Stamped"),
        "gas": TopicRecorder(ros_transport, "/oslkit/gas", "geometry_msgs/Vector3Stamped"),
        "diag": TopicRecorder(ros_transport, "/diagnostics", "diagnostic_msgs/DiagnosticArray"),
    }
    try:
        # ready: both ports open (pyserial flushes input on open) and every topic connected
        def ready() -> bool:
            msgs = recorders["diag"].snapshot()
            if not msgs:
                return False
            values = diagnostic_values(msgs[-1][1])
            return (all(values.get(f"oslkit: {d}", {}).get("port_open") == "1"
                        for d in ("WindSonic", "MQ-3"))
                    and all(r.subscription.publisher_count() >= 1 for r in recorders.values()))

        wait_until(ready, "the sensor node's ports and topics", check=node.check_running)
        yield node, wind_pty, gas_pty, recorders
    finally:
        node.stop()
        for recorder in recorders.values():
            recorder.close()


def _last_counters(recorder: TopicRecorder, device: str) -> dict[str, str]:
    msgs = recorder.snapshot()
    return diagnostic_values(msgs[-1][1]).get(f"oslkit: {device}", {}) if msgs else {}


def _feed(node, wind_pty, gas_pty, recorders) -> None:
    """Write both streams and wait until both good frames of each are published and the
    diagnostics count every drop."""
    for chunk in WIND_STREAM:
        wind_pty.write(chunk)
    for chunk in GAS_STREAM:
        gas_pty.write(chunk)
    recorders["wind"].wait_for(lambda m: len(m) >= 2, what="two wind messages")
    recorders["gas"].wait_for(lambda m: len(m) >= 2, what="two gas messages")
    wait_until(lambda: _last_counters(recorders["diag"], "WindSonic").get("frames") == "2"
               and _last_counters(recorders["diag"], "MQ-3").get("frames") == "2",
               "the diagnostics to count the frames", check=node.check_running)


def test_topics_carry_only_the_good_frames_and_diagnostics_count_the_drops(chain):
    node, wind_pty, gas_pty, recorders = chain
    _feed(node, wind_pty, gas_pty, recorders)

    wind = recorders["wind"].snapshot()
    assert len(wind) == 2 and {caller for caller, _ in wind} == {node.name}
    (_, first), (_, second) = wind
    assert first.header.frame_id == "windsonic_link" and first.header.stamp.to_sec() > 0
    # from the mark's right (90°) the air blows to its left: +y in REP 103
    assert (first.vector.x, first.vector.y, first.vector.z) == pytest.approx((0.0, 2.0, 0.0),
                                                                             abs=1e-9)
    assert (second.vector.x, second.vector.y) == pytest.approx((1.0, 0.0), abs=1e-9)
    assert second.header.stamp >= first.header.stamp

    gas = recorders["gas"].snapshot()
    assert [(m.vector.x, m.vector.y) for _, m in gas] == [(300.0, 1.0), (250.0, 5.0)]
    assert gas[0][1].header.frame_id == "mq3_link"

    ws = _last_counters(recorders["diag"], "WindSonic")
    assert (ws["dropped_checksum"], ws["dropped_garbage"], ws["dropped_status"]) == ("1", "1", "1")
    assert ws["port_open"] == "1" and float(ws["last_frame_age_s"]) >= 0
    mq3 = _last_counters(recorders["diag"], "MQ-3")
    assert (mq3["dropped_checksum"], mq3["dropped_garbage"], mq3["dropped_device_error"]) \
        == ("1", "1", "1")
    # seq 2 failed its checksum and seq 4 never came; 3 was dropped for its status, not lost
    assert mq3["gap_frames"] == "2"
    status = {s.name: s for s in recorders["diag"].snapshot()[-1][1].status}
    assert status["oslkit: MQ-3"].hardware_id == str(gas_pty.port)
    assert status["oslkit: WindSonic"].level == 0  # OK


def _session(make_session, ros_master, *overrides: str):
    return make_session("platform=ros1", f"platform.master_uri={ros_master.uri}",
                        "platform.use_sim_time=false", "platform.node_name=oslkit_test",
                        "world=map", "plume_source=none",
                        "sensor@sensors.chemical=mq3_ros", "sensor@sensors.anemometer=windsonic_ros",
                        *overrides)


def test_ros_sensors_in_a_session_read_the_topics(chain, make_session, ros_master):
    node, wind_pty, gas_pty, recorders = chain
    session = _session(make_session, ros_master, "sensors.chemical.baseline_counts=200",
                       "sensors.chemical.max_age_s=5", "sensors.anemometer.max_age_s=5",
                       "sensors.anemometer.mount_offset_deg=90",
                       "sensors.anemometer.first_frame_timeout_s=0",
                       "sensors.chemical.first_frame_timeout_s=0")
    pipeline = session.pipeline
    gas_sensor, wind_sensor = pipeline.sensors["chemical"], pipeline.sensors["anemometer"]
    assert type(gas_sensor).__name__ == "MQ3RosSensor"
    state = RobotState(np.array([[400.0, 0.0]]), np.array([0.0]))
    ids = np.arange(1)
    with pipeline.platform:
        for sensor in (gas_sensor, wind_sensor):
            sensor.reset(1)
        before = gas_sensor.read(state, 0, ids)
        assert math.isnan(before["concentration"][0]) and before["gas_age_s"][0] == math.inf
        wait_until(lambda: gas_sensor._subscription.publisher_count() >= 1
                   and wind_sensor._subscription.publisher_count() >= 1,
                   "the sensors' subscriptions", check=node.check_running)
        _feed(node, wind_pty, gas_pty, recorders)
        wait_until(lambda: gas_sensor.read(state, 0, ids)["gas_adc_counts"][0] == 250.0
                   and wind_sensor.read(state, 0, ids)["wind_speed_sensor_mps"][0]
                   == pytest.approx(1.0), "the sensors' latest readings")
        gas = gas_sensor.read(state, 1, ids)
        wind = wind_sensor.read(state, 1, ids)
        now = pipeline.platform.now_s()
    assert gas["concentration"][0] == pytest.approx(50.0)       # 250 counts − 200 baseline
    assert gas["concentration_norm"][0] == pytest.approx(50.0 / 600.0)
    assert math.isnan(gas["concentration_ppm"][0]) and gas["gas_stale"][0] == 0.0
    last_stamp = recorders["gas"].snapshot()[-1][1].header.stamp.to_sec()
    assert 0.0 <= gas["gas_age_s"][0] <= now - last_stamp + 1e-6
    assert wind["wind_direction_sensor_deg"][0] == pytest.approx(180.0)
    # from behind the North mark, the mark to the robot's right (mount 90°), heading 0: the
    # wind comes from the robot's left (+y) and blows toward −y
    assert (wind["wind_u"][0], wind["wind_v"][0]) == pytest.approx((0.0, -1.0), abs=1e-9)
    assert 0.0 <= wind["wind_age_s"][0] < TIMEOUT_S and wind["wind_stale"][0] == 0.0


def test_ros_sensors_without_a_ros_platform_are_one_sentence(make_session):
    session = make_session("world=map", "plume_source=none", "sensor@sensors.chemical=mq3_ros",
                           "sensor@sensors.anemometer=windsonic_ros")
    with pytest.raises(ConfigError, match=r"sensor@sensors.\w+=\w+_ros reads the ROS topic "
                                          r"/oslkit/\w+ and needs a ROS platform: add "
                                          r"platform=ros1 \(this run has platform=sim\)"):
        session.pipeline


def test_deadman_stops_the_base_when_commands_stop(chain, ros_transport):
    node, _, _, recorders = chain
    cmd = TopicRecorder(ros_transport, "/cmd_vel", "geometry_msgs/Twist")
    Twist = ros_transport.message("geometry_msgs/Twist")
    pub = ros_transport.publisher("/cmd_vel", Twist)
    try:
        # the node subscribes and publishes /cmd_vel; this process does both too
        wait_until(lambda: pub.subscriber_count() >= 2 and cmd.subscription.publisher_count() >= 2,
                   "the /cmd_vel connections", check=node.check_running)
        command = Twist()
        command.linear.x, command.angular.z = 0.1, 0.3
        sent = time.monotonic()
        pub.publish(command)
        cmd.wait_for(lambda m: any(c == node.name for c, _ in m), what="the dead-man's Twist")
        waited = time.monotonic() - sent
        stops = [msg for caller, msg in cmd.snapshot() if caller == node.name]
        assert len(stops) == 1
        zero = stops[0]
        assert (zero.linear.x, zero.linear.y, zero.linear.z, zero.angular.x, zero.angular.y,
                zero.angular.z) == (0.0,) * 6
        assert DEADMAN_S * 0.8 <= waited <= DEADMAN_S + 5.0
        wait_until(lambda: _last_counters(recorders["diag"], "dead-man").get("fired") == "1",
                   "the dead-man's counter")
    finally:
        pub.close()
        cmd.close()


# ------------------------------------------------------------------ the robot's Python
def _vermin() -> str:
    vermin = shutil.which("vermin", path=str(Path(sys.executable).parent)) or shutil.which("vermin")
    assert vermin, "vermin is not installed: pip install 'oslkit[test]'"
    return vermin


def test_the_node_needs_at_most_python_3_8():
    proc = subprocess.run([_vermin(), "--no-tips", "--violations", "--target=3.8-",
                           "--eval-annotations", str(NODE)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_node_imports_only_the_standard_library_ros_and_pyserial():
    allowed = set(sys.stdlib_module_names) | {"__future__", "rospy", "serial", "geometry_msgs",
                                              "diagnostic_msgs"}
    tree = ast.parse(NODE.read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module or "" for n in ast.walk(tree)
                 if isinstance(n, ast.ImportFrom) and n.level == 0}
    assert {name.split(".")[0] for name in imported} <= allowed, imported


def test_the_node_loads_the_protocols_without_oslkit_or_numpy(tmp_path):
    """From a checkout, and from a copy next to the node (the robot's install step)."""
    code = ("import importlib.util, sys\n"
            "spec = importlib.util.spec_from_file_location('node', sys.argv[1])\n"
            "node = importlib.util.module_from_spec(spec); spec.loader.exec_module(node)\n"
            "p = node.load_protocols()\n"
            "print(p.__file__)\n"
            "assert p.MQ3Parser().feed(p.encode_mq3(1, 300))[0].adc_counts == 300\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'oslkit', 'oslkit_plugins', 'yaml')))\n")
    copy = tmp_path / "robot"
    copy.mkdir()
    shutil.copy(NODE, copy / NODE.name)
    shutil.copytree(Path(NODE).parents[2] / "plugins" / "turtlebot3" / "protocols",
                    copy / "protocols", ignore=shutil.ignore_patterns("__pycache__"))
    for script, folder in ((NODE, NODE.parents[2] / "plugins"), (copy / NODE.name, copy)):
        proc = subprocess.run([sys.executable, "-I", "-c", code, str(script)],
                              capture_output=True, text=True, timeout=60, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        where, modules = proc.stdout.splitlines()
        assert where.startswith(str(folder)) and modules == "[]"


def test_the_launch_file_runs_the_node_with_its_parameters():
    root = ET.parse(LAUNCH).getroot()
    nodes = root.findall(".//node")
    assert [(n.get("pkg"), n.get("type")) for n in nodes] == [("oslkit_hardware", NODE.name)]
    source = NODE.read_text()
    for param in nodes[0].findall("param"):
        assert f'p("{param.get("name")}"' in source or \
            f'p(key + "_{param.get("name").split("_", 1)[1]}"' in source, param.get("name")
    includes = root.findall(".//include")
    assert includes and "turtlebot3_bringup" in includes[0].get("file")
    assert includes[0].get("if") == "$(arg bringup)"
