"""Serial bytes → the ROS 2 robot-side node → ROS 2 topics → ``mq3_ros``/``windsonic_ros`` in a
Session with ``platform=ros2``: the node (``hardware/ros2/oslkit_sensor_node.py``, a
subprocess on this venv's rclpy) reads two socat pseudo-terminals that the test writes
WindSonic and MQ-3 frames into, good and bad; a probe node records its topics; the PC-side
sensors run in a ROS 2 process of their own (ros2_fixtures.py says why); the node's dead-man
stops the base when commands stop. The frames are test_ros_sensor_chain.py's (ROS 1)."""

from __future__ import annotations

import ast
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from test_ros_sensor_chain import DEADMAN_S, GAS_STREAM, WIND_STREAM

REPO = Path(__file__).resolve().parents[2]
NODE2 = REPO / "hardware" / "ros2" / "oslkit_sensor_node.py"
LAUNCH2 = NODE2.with_name("oslkit_sensors.launch.py")
VECTOR, DIAGNOSTICS, TWIST = ("geometry_msgs/Vector3Stamped", "diagnostic_msgs/DiagnosticArray",
                              "geometry_msgs/Twist")


class Topics:
    """What the probe node received, by topic."""

    def __init__(self, probe: Any, node: Any) -> None:
        self.probe, self.node = probe, node

    def of(self, topic: str) -> list[dict]:
        return self.probe.received(topic)

    def diagnostics(self) -> dict[str, dict[str, Any]]:
        """The last /diagnostics: status name → its values, level and hardware id."""
        msgs = self.of("/diagnostics")
        if not msgs:
            return {}
        return {s["name"]: {**{kv["key"]: kv["value"] for kv in s["values"]},
                            "_level": s["level"], "_hardware_id": s["hardware_id"]}
                for s in msgs[-1]["msg"]["status"]}

    def wait(self, condition, what: str, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            self.node.check_running()
            assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting " \
                                                f"for {what}: {self.node.output()}"
            time.sleep(0.02)


@pytest.fixture
def chain2(ros2_process, ros2_node, pty_pair):
    """The ROS 2 node on two fresh pty pairs, and a probe recording its topics."""
    wind_pty, gas_pty = pty_pair("windsonic"), pty_pair("mq3")
    node = ros2_process([sys.executable, str(NODE2), "--ros-args", "-r",
                         "__node:=oslkit_sensors_test", "-p", f"windsonic_port:={wind_pty.port}",
                         "-p", f"mq3_port:={gas_pty.port}", "-p",
                         f"deadman_timeout_s:={DEADMAN_S}", "-p", "diagnostics_period_s:=0.1"],
                        "sensor-node", reads_stdin=False)
    probe = ros2_node("probe", json.dumps({
        "subscribe": [["/oslkit/wind", VECTOR], ["/oslkit/gas", VECTOR],
                      ["/diagnostics", DIAGNOSTICS], ["/cmd_vel", TWIST]],
        "publish": [["/cmd_vel", TWIST]]}))
    topics = Topics(probe, node)

    # ready: both ports open (pyserial flushes input on open) and every topic connected
    def ready() -> bool:
        diag = topics.diagnostics()
        return all(diag.get(f"oslkit: {d}", {}).get("port_open") == "1"
                   for d in ("WindSonic", "MQ-3"))

    topics.wait(ready, "the sensor node's ports")
    counts = probe.ask("count", timeout_s=10)
    assert all(n >= 1 for n in counts["publishers"].values()), counts
    return node, wind_pty, gas_pty, topics


def _feed(wind_pty, gas_pty, topics: Topics) -> None:
    """Write both streams; wait until both good frames of each are published and the
    diagnostics count them."""
    for chunk in WIND_STREAM:
        wind_pty.write(chunk)
    for chunk in GAS_STREAM:
        gas_pty.write(chunk)
    topics.wait(lambda: len(topics.of("/oslkit/wind")) >= 2
                and len(topics.of("/oslkit/gas")) >= 2, "two wind and two gas messages")
    topics.wait(lambda: topics.diagnostics().get("oslkit: WindSonic", {}).get("frames") == "2"
                and topics.diagnostics().get("oslkit: MQ-3", {}).get("frames") == "2",
                "the diagnostics to count the frames")


def stamp_s(msg: dict) -> float:
    return msg["header"]["stamp"]["sec"] + msg["header"]["stamp"]["nanosec"] * 1e-9


def test_topics_carry_only_the_good_frames_and_diagnostics_count_the_drops(chain2):
    node, wind_pty, gas_pty, topics = chain2
    _feed(wind_pty, gas_pty, topics)
    wind = [m["msg"] for m in topics.of("/oslkit/wind")]
    assert len(wind) == 2
    first, second = wind
    assert first["header"]["frame_id"] == "windsonic_link" and stamp_s(first) > 0
    # from the mark's right (90°) the air blows to its left: +y in REP 103
    v = first["vector"]
    assert (v["x"], v["y"], v["z"]) == pytest.approx((0.0, 2.0, 0.0), abs=1e-9)
    assert (second["vector"]["x"], second["vector"]["y"]) == pytest.approx((1.0, 0.0), abs=1e-9)
    assert stamp_s(second) >= stamp_s(first)
    gas = [m["msg"] for m in topics.of("/oslkit/gas")]
    assert [(m["vector"]["x"], m["vector"]["y"]) for m in gas] == [(300.0, 1.0), (250.0, 5.0)]
    assert gas[0]["header"]["frame_id"] == "mq3_link"
    diag = topics.diagnostics()
    ws, mq3 = diag["oslkit: WindSonic"], diag["oslkit: MQ-3"]
    assert (ws["dropped_checksum"], ws["dropped_garbage"], ws["dropped_status"]) == ("1", "1", "1")
    assert ws["port_open"] == "1" and float(ws["last_frame_age_s"]) >= 0
    assert (mq3["dropped_checksum"], mq3["dropped_garbage"], mq3["dropped_device_error"]) \
        == ("1", "1", "1")
    assert mq3["gap_frames"] == "2"
    assert mq3["_hardware_id"] == str(gas_pty.port)
    assert ws["_level"] == 0  # OK (a byte in ROS 2)


def test_ros_sensors_in_a_session_on_ros2_read_the_topics(chain2, ros2_node):
    node, wind_pty, gas_pty, topics = chain2
    session = ros2_node("session", "sensors.chemical.baseline_counts=200",
                        "sensors.chemical.max_age_s=5", "sensors.anemometer.max_age_s=5",
                        "sensors.anemometer.mount_offset_deg=90",
                        "sensors.anemometer.first_frame_timeout_s=0",
                        "sensors.chemical.first_frame_timeout_s=0")
    info = session.next()
    assert info["types"] == ["MQ3RosSensor", "WindSonicRosSensor"]
    assert info["platform"] == "Ros2Transport"
    assert math.isnan(info["before"]["concentration"]) and info["before"]["gas_age_s"] == math.inf
    _feed(wind_pty, gas_pty, topics)
    out = session.ask("wait 250 1.0")
    assert "error" not in out, out
    gas, wind = out["gas"], out["wind"]
    assert gas["concentration"] == pytest.approx(50.0)       # 250 counts − 200 baseline
    assert gas["concentration_norm"] == pytest.approx(50.0 / 600.0)
    assert math.isnan(gas["concentration_ppm"]) and gas["gas_stale"] == 0.0
    last_stamp = stamp_s(topics.of("/oslkit/gas")[-1]["msg"])
    assert out["gas_stamp_s"] == pytest.approx(last_stamp, abs=1e-6)  # the header stamp
    assert 0.0 <= gas["gas_age_s"] <= out["now_s"] - last_stamp + 1e-6
    assert wind["wind_direction_sensor_deg"] == pytest.approx(180.0)
    assert (wind["wind_u"], wind["wind_v"]) == pytest.approx((0.0, -1.0), abs=1e-9)
    assert 0.0 <= wind["wind_age_s"] < 30 and wind["wind_stale"] == 0.0


def test_deadman_stops_the_base_when_commands_stop(chain2):
    node, _, _, topics = chain2
    probe = topics.probe
    topics.wait(lambda: probe.ask("count")["subscribers"]["/cmd_vel"] >= 1,
                "the node's /cmd_vel subscription")
    before = len(topics.of("/cmd_vel"))
    probe.send(f"pub /cmd_vel {json.dumps({'linear': {'x': 0.1}, 'angular': {'z': 0.3}})}")
    sent = probe.next(where=lambda m: "sent" in m)["t"]

    def zeros() -> list[dict]:
        return [m for m in topics.of("/cmd_vel")[before:]
                if not any(m["msg"]["linear"].values()) and not any(m["msg"]["angular"].values())]

    topics.wait(lambda: zeros(), "the dead-man's zero Twist")
    waited = zeros()[0]["t"] - sent
    assert DEADMAN_S * 0.8 <= waited <= DEADMAN_S + 5.0
    topics.wait(lambda: topics.diagnostics().get("oslkit: dead-man", {}).get("fired") == "1",
                "the dead-man's counter")
    time.sleep(DEADMAN_S + 0.2)  # its own zero Twist did not re-arm it
    assert len(zeros()) == 1 and topics.diagnostics()["oslkit: dead-man"]["fired"] == "1"


# ------------------------------------------------------------------ the package, on paper
def _call_kwargs(tree: ast.AST, name: str) -> dict[str, Any]:
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]
    assert len(calls) == 1, f"one {name}(...) call expected"
    return {k.arg: k.value for k in calls[0].keywords}


def test_the_ros2_launch_file_and_package_run_the_node_with_its_parameters():
    """Checked by reading them (no ROS 2 launch here): the launch file's Node is the package's
    executable, its arguments are the node's parameters with the node's defaults, and the
    ament_python package (package.xml, setup.py, setup.cfg, resource marker) names it."""
    import xml.etree.ElementTree as ET

    from oslkit_plugins.turtlebot3.protocols import sensor_node as core

    launch = ast.parse(LAUNCH2.read_text())
    node = _call_kwargs(launch, "Node")
    assert (ast.literal_eval(node["package"]), ast.literal_eval(node["executable"])) == \
        ("oslkit_hardware", "oslkit_sensor_node")
    table = next(n.value for n in ast.walk(launch) if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], "id", "") == "PARAMETERS")
    rows = [(ast.literal_eval(r.elts[0]), ast.literal_eval(r.elts[1])) for r in table.elts]
    assert [name for name, _ in rows] == [name for name, _ in core.PARAMETERS]
    assert [default for _, default in rows] == [str(d) for _, d in core.PARAMETERS]
    folder = NODE2.parent
    manifest = ET.parse(folder / "package.xml").getroot()
    assert manifest.get("format") == "3" and manifest.findtext("name") == "oslkit_hardware"
    assert manifest.find("export/build_type").text == "ament_python"
    depends = {d.text for d in manifest.findall("exec_depend")}
    assert {"rclpy", "geometry_msgs", "diagnostic_msgs", "python3-serial",
            "launch_ros"} <= depends
    setup = _call_kwargs(ast.parse((folder / "setup.py").read_text()), "setup")
    assert ast.literal_eval(setup["py_modules"]) == [NODE2.stem]
    assert "oslkit_sensor_node = oslkit_sensor_node:main" in \
        ast.literal_eval(setup["entry_points"])["console_scripts"]
    assert (folder / "resource" / "oslkit_hardware").is_file()
    cfg = (folder / "setup.cfg").read_text()
    assert "install_scripts=$base/lib/oslkit_hardware" in cfg
    assert "script_dir=$base/lib/oslkit_hardware" in cfg


def test_the_shared_dead_man_arms_on_moving_commands_only():
    """The one dead-man of both nodes (protocols/sensor_node.py): a moving Twist arms it, a
    zero one (its own, or another node's stop) disarms it, and it fires once per silence."""
    import logging
    from types import SimpleNamespace

    from oslkit_plugins.turtlebot3.protocols.sensor_node import DeadMan, is_moving

    def twist(v: float = 0.0, w: float = 0.0) -> Any:
        return SimpleNamespace(linear=SimpleNamespace(x=v, y=0.0, z=0.0),
                               angular=SimpleNamespace(x=0.0, y=0.0, z=w))

    assert is_moving(twist(w=0.1)) and not is_moving(twist())
    zeros: list[int] = []
    deadman = DeadMan(0.05, lambda: zeros.append(1), logging.getLogger("test"))
    deadman.poll()
    assert zeros == []                   # before the first command: nothing
    deadman.command(is_moving(twist(v=0.1)))
    deadman.command(is_moving(twist()))  # stopped by someone: disarmed
    time.sleep(0.08)
    deadman.poll()
    assert zeros == []
    deadman.command(is_moving(twist(v=0.1)))
    time.sleep(0.08)
    deadman.poll()
    deadman.command(is_moving(twist()))  # its own zero Twist, heard back
    time.sleep(0.08)
    deadman.poll()
    assert zeros == [1] and deadman.fired == 1
