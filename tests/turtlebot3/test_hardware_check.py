"""``python -m oslkit hardware check``, the pre-flight check, against real components: a real
rosmaster, the simulated Turtlebot3 node (``/odom``, ``/cmd_vel``; a subprocess), the
robot-side sensor node (a subprocess) fed by socat pseudo-terminals; serial ports read
straight from ptys (bench mode); calibration files on disk."""

from __future__ import annotations

import datetime
import io
import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Callable, Iterator

import pytest
import yaml

from oslkit_plugins.turtlebot3 import check
from oslkit_plugins.turtlebot3.calibration import MQ3Calibration, write_calibration
from oslkit_plugins.turtlebot3.cli import main as hardware_main
from oslkit_plugins.turtlebot3.protocols import encode_mq3, encode_windsonic

from sensor_node_rig import SensorNodeProcess, TopicRecorder
from serial_rig import TIMEOUT_S

SIM = Path(__file__).with_name("sim_turtlebot.py")


class PacedWriter(threading.Thread):
    """Writes ``make(k)`` into a pty pair every ``period_s`` (on a schedule, as a device
    does) until :meth:`stop`."""

    def __init__(self, pair, period_s: float, make: Callable[[int], bytes]) -> None:
        super().__init__(daemon=True)
        self.pair, self.period_s, self.make = pair, period_s, make
        self._stop_event = threading.Event()

    def run(self) -> None:
        k, next_t = 0, time.monotonic()
        try:
            while not self._stop_event.is_set():
                self.pair.write(self.make(k))
                k += 1
                next_t += self.period_s
                self._stop_event.wait(max(0.0, next_t - time.monotonic()))
        except OSError:  # the pair was closed under us (teardown)
            pass

    def stop(self) -> None:
        self._stop_event.set()
        self.join(TIMEOUT_S)


@pytest.fixture
def writers() -> Iterator[Callable[..., PacedWriter]]:
    started: list[PacedWriter] = []

    def _start(pair, period_s: float, make: Callable[[int], bytes]) -> PacedWriter:
        started.append(PacedWriter(pair, period_s, make))
        started[-1].start()
        return started[-1]

    yield _start
    for writer in started:
        writer.stop()


@pytest.fixture
def sim_base(ros_master) -> Iterator[subprocess.Popen]:
    """The simulated Turtlebot3 on ``/cmd_vel`` and ``/odom`` (30 Hz), as a node of its own."""
    env = ros_master.env()
    env["PYTHONUNBUFFERED"] = "1"
    proc = subprocess.Popen([sys.executable, str(SIM)], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)
    try:
        for line in proc.stdout:
            if line.strip() == "READY":
                break
        else:
            raise AssertionError(f"the simulated robot did not start: {proc.communicate()[1]}")
        threading.Thread(target=proc.stdout.read, daemon=True).start()  # drain its Twist lines
        yield proc
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def run_check(env: dict, *args: str, timeout: float = TIMEOUT_S * 2) -> tuple[int, str, str]:
    """``python -m oslkit hardware check ARGS`` as a user runs it."""
    proc = subprocess.run([sys.executable, "-m", "oslkit", "hardware", "check", *args], env=env,
                          capture_output=True, text=True, encoding="utf-8", timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def by_what(report: dict) -> dict[str, dict]:
    return {item["what"]: item for item in report["items"]}


def main_json(*args: str) -> tuple[int, dict]:
    """The command in this process (no ROS items), its JSON."""
    out = io.StringIO()
    code = hardware_main(["check", "--json", *args], out=out)
    return code, json.loads(out.getvalue())


# ---------------------------------------------------------------------------- over ROS
def test_check_passes_with_the_base_and_the_sensor_node(ros_master, ros_transport, sim_base,
                                                        pty_pair, writers, cli_environ,
                                                        tmp_path):
    wind_pty, gas_pty = pty_pair("windsonic"), pty_pair("mq3")
    node = SensorNodeProcess(ros_master, "oslkit_sensors", tmp_path / "node.log",
                             windsonic_port=wind_pty.port, mq3_port=gas_pty.port,
                             diagnostics_period_s=0.2)
    gas_seen = TopicRecorder(ros_transport, "/oslkit/gas", "geometry_msgs/Vector3Stamped")
    try:
        writers(gas_pty, 0.1, lambda k: encode_mq3(k, 150))          # the sketch's 10 Hz
        writers(wind_pty, 0.25, lambda k: encode_windsonic(90, 1.0))  # the WindSonic at 4 Hz
        gas_seen.wait_for(lambda m: len(m) >= 2, what="the node's gas messages")
        cal = tmp_path / "mq3_calibration.yaml"
        write_calibration(cal, MQ3Calibration(baseline_counts=101.5, gain_counts_per_ppm=0.8,
                                              written=datetime.datetime.now(
                                                  datetime.timezone.utc).isoformat()))
        code, out, err = run_check(ros_master.env(cli_environ), "--seconds", "3", "--json",
                                   "--calibration", str(cal))
        node.check_running()
    finally:
        gas_seen.close()
        node.stop()
    assert code == 0, out + err
    report = json.loads(out)
    items = by_what(report)
    assert report["ok"] and report["exit_status"] == 0
    assert items["ROS master"]["status"] == "ok"
    assert items["ROS master"]["data"]["source"] == "from ROS_MASTER_URI"
    assert items["ROS_IP (this PC's address)"]["status"] == "ok"
    odom = items["/odom (nav_msgs/Odometry)"]
    gas = items["/oslkit/gas (geometry_msgs/Vector3Stamped)"]
    wind = items["/oslkit/wind (geometry_msgs/Vector3Stamped)"]
    assert all(i["status"] == "ok" for i in (odom, gas, wind)), (odom, gas, wind)
    assert 20 <= odom["data"]["rate_hz"] <= 40          # the simulated base sends 30 Hz
    assert 7 <= gas["data"]["rate_hz"] <= 13
    assert 2.5 <= wind["data"]["rate_hz"] <= 5.5
    assert odom["data"]["publisher_nodes"] == ["/sim_turtlebot3"]
    assert gas["data"]["publisher_nodes"] == ["/oslkit_sensors"]
    assert 0 <= gas["data"]["latest_age_s"] < 0.5 and gas["data"]["age_from"] == "header stamp"
    offset = items["clock offset (PC − robot stamps)"]
    assert offset["status"] == "ok" and abs(offset["data"]["offset_s"]) < 0.1
    assert items["use_sim_time"]["data"]["use_sim_time"] is False
    assert items["/diagnostics: oslkit: MQ-3"]["status"] == "ok"
    assert "frames" in items["/diagnostics: oslkit: WindSonic"]["value"]
    cmd = items["/cmd_vel subscribers (the base)"]
    assert cmd["status"] == "ok" and "/sim_turtlebot3" in cmd["data"]["subscriber_nodes"]
    calibration = items[f"MQ-3 calibration {cal}"]
    assert calibration["status"] == "ok" and calibration["data"]["baseline_counts"] == 101.5


def test_check_without_the_sensor_node_fails_naming_its_topics(ros_master, sim_base,
                                                               cli_environ):
    code, out, err = run_check(ros_master.env(cli_environ), "--seconds", "1.5")
    assert code == 1, out + err
    lines = out.splitlines()
    for topic in ("/oslkit/gas", "/oslkit/wind"):
        line = next(x for x in lines if x.startswith(topic + " "))
        assert "FAIL" in line and "no publisher" in line and "oslkit_sensors.launch" in line
    assert next(x for x in lines if x.startswith("/odom ")).split()[2] == "ok"
    assert "WARN" in next(x for x in lines if x.startswith("/diagnostics "))  # optional
    assert lines[-1].startswith("FAIL: 2 required item(s) failed: /oslkit/gas")
    assert "Traceback" not in out + err


def test_check_without_a_master_is_exit_1_naming_ros_master_uri(ros1_installed, cli_environ):
    from oslkit.net import free_port

    uri = f"http://127.0.0.1:{free_port()}"
    env = dict(cli_environ, ROS_MASTER_URI=uri, ROS_IP="127.0.0.1")
    started = time.monotonic()
    code, out, err = run_check(env, "--connect-timeout-s", "0.5")
    assert code == 1, out + err
    master = next(x for x in out.splitlines() if x.startswith("ROS master"))
    assert f"no answer at {uri} (from ROS_MASTER_URI) within 0.5 s" in master
    assert "FAIL" in master and "ROS_MASTER_URI=http://<robot>:11311" in master
    assert "not checked: no ROS master" in out and "Traceback" not in out + err
    assert time.monotonic() - started < TIMEOUT_S  # no topic was waited for


def test_check_without_ros_installed_is_one_sentence(monkeypatch, capsys):
    from oslkit.cli import run_command

    monkeypatch.setitem(sys.modules, "rospy", None)  # as where ROS 1 is not installed
    assert run_command("hardware", ["check", "--master-uri", "http://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "hardware check (its ROS items; --no-ros skips them) needs ROS 1 (rospy)" in err
    assert "apt-get install python3-rospy" in err


def test_ros_ip_is_judged_against_the_masters_address():
    local = check.ros_ip_item(None, "http://127.0.0.1:11311")
    assert local.status == "ok" and "the master is on this PC" in local.value
    assert check.ros_ip_item("127.0.0.1", "http://localhost:11311").status == "ok"
    foreign = check.ros_ip_item("203.0.113.7", "http://127.0.0.1:11311")  # TEST-NET-3
    assert foreign.status == "FAIL" and "not an address of this PC" in foreign.value
    remote = check.ros_ip_item("127.0.0.1", "http://192.0.2.10:11311")    # TEST-NET-1
    assert remote.status == "FAIL" and "cannot connect back to loopback" in remote.value


class _FakeProbe:
    def __init__(self, topic: str, arrivals: list[float], stamps: list[float]) -> None:
        self.spec = check.TopicSpec(topic, "geometry_msgs/Vector3Stamped", True)
        self._snap = (arrivals, stamps, None)

    def snapshot(self):
        return self._snap


@pytest.mark.parametrize("skew_s, status", [(0.004, "ok"), (0.3, "WARN"), (-2.0, "FAIL")])
def test_the_clock_offset_warns_then_fails(skew_s, status):
    # arrival = stamp + skew + the network's delay (2…9 ms): the smallest difference is taken
    stamps = [100.0 + 0.1 * k for k in range(10)]
    arrivals = [s + skew_s + 0.002 + 0.007 * (k % 2) for k, s in enumerate(stamps)]
    item = check.clock_offset_item([_FakeProbe("/oslkit/gas", arrivals, stamps)], 0.1)
    assert item.status == status
    assert item.data["offset_s"] == pytest.approx(skew_s + 0.002)
    if status != "ok":
        assert "chrony" in item.advice


# ---------------------------------------------------------------------------- bench mode
def test_bench_check_of_both_serial_devices_passes(pty_pair, writers, cli_environ, tmp_path):
    gas, wind = pty_pair("mq3"), pty_pair("ws")
    writers(gas, 0.05, lambda k: encode_mq3(k, 120) + (b"noise\r\n" if k == 5 else b""))
    writers(wind, 0.1, lambda k: encode_windsonic(180, 0.8))
    code, out, err = run_check(cli_environ, "--no-ros", "--mq3-port", str(gas.port),
                               "--windsonic-port", str(wind.port), "--seconds", "1.5", "--json")
    assert code == 0, out + err
    items = by_what(json.loads(out))
    mq3, ws = items[f"MQ-3 on {gas.port}"], items[f"WindSonic on {wind.port}"]
    assert mq3["status"] == "ok" and ws["status"] == "ok", (mq3, ws)
    assert mq3["data"]["frames"] >= 10 and mq3["data"]["dropped_garbage"] <= 1
    assert ws["data"]["frames"] >= 5 and ws["data"]["rate_hz"] > 3
    assert "ROS master" not in items  # --no-ros: nothing of ROS, and no rospy needed
    assert items["MQ-3 calibration"]["status"] == "WARN"  # none given: not required


def test_bench_check_with_garbage_only_fails(pty_pair, writers):
    pair = pty_pair("junk")
    writers(pair, 0.05, lambda k: b"\x00\xff line noise at the wrong baud rate \r\n")
    code, report = main_json("--no-ros", "--windsonic-port", str(pair.port), "--seconds", "1")
    assert code == 1 and not report["ok"]
    item = by_what(report)[f"WindSonic on {pair.port}"]
    assert item["status"] == "FAIL" and item["data"]["frames"] == 0
    assert item["data"]["dropped_garbage"] >= 1 and "baud rate (9600)" in item["advice"]


def test_bench_check_of_a_warming_mq3_says_preheat(pty_pair, writers):
    pair = pty_pair("warm")
    writers(pair, 0.05, lambda k: encode_mq3(k, 90, status=1))
    code, report = main_json("--no-ros", "--mq3-port", str(pair.port), "--seconds", "0.8")
    item = by_what(report)[f"MQ-3 on {pair.port}"]
    assert code == 1 and item["status"] == "FAIL" and "warming up" in item["advice"]


def test_bench_check_of_a_missing_port_fails(tmp_path):
    missing = "/dev/oslkit-not-plugged-in"
    code, report = main_json("--no-ros", "--mq3-port", missing, "--seconds", "0.5")
    item = by_what(report)[f"MQ-3 on {missing}"]
    assert code == 1 and item["status"] == "FAIL" and item["value"] == "the port does not exist"


# ---------------------------------------------------------------------------- calibration
def test_calibration_missing_valid_corrupt_and_old(tmp_path):
    now = datetime.datetime(2025, 6, 1, tzinfo=datetime.timezone.utc)
    missing = check.calibration_item(tmp_path / "none.yaml", 30, now)
    assert missing.status == "FAIL" and missing.value == "missing"
    assert "hardware calibrate-mq3" in missing.advice

    good = tmp_path / "good.yaml"
    write_calibration(good, MQ3Calibration(baseline_counts=98.0, gain_counts_per_ppm=0.85,
                                           written="2025-05-30T12:00:00+00:00"))
    item = check.calibration_item(good, 30, now)
    assert item.status == "ok" and item.data["age_days"] == pytest.approx(1.5)
    assert "baseline 98.0 counts, gain 0.85 counts/ppm, 1.5 days old" == item.value

    old = check.calibration_item(good, 1, now)
    assert old.status == "WARN" and "recalibrate" in old.advice

    corrupt = tmp_path / "corrupt.yaml"
    corrupt.write_text("baseline_counts: [unclosed\n")
    bad = check.calibration_item(corrupt, 30, now)
    assert bad.status == "FAIL" and bad.value == "invalid" and "cannot be read" in bad.advice
    negative = tmp_path / "negative.yaml"
    negative.write_text(yaml.safe_dump({"baseline_counts": -3}))
    assert check.calibration_item(negative, 30, now).status == "FAIL"

    # through the command: a required item once given
    code, report = main_json("--no-ros", "--calibration", str(corrupt))
    assert code == 1 and report["items"][-1]["status"] == "FAIL"
    code, report = main_json("--no-ros", "--calibration", str(good))
    assert code == 0


def test_a_hand_written_calibration_is_aged_by_its_file_time(tmp_path):
    path = tmp_path / "hand.yaml"
    path.write_text("baseline_counts: 100\n")
    item = check.calibration_item(path, 30)
    assert item.status == "ok" and item.data["age_from"] == "file time"
    assert "no gain" in item.value


def test_a_bad_command_line_is_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        hardware_main(["check", "--seconds", "0"])
    assert exc.value.code == 2 and "--seconds: must be > 0" in capsys.readouterr().err


def test_the_table_has_one_line_per_item():
    items = [check.Item("ROS master", "ok", "answers at http://x:11311 (from ROS_MASTER_URI)"),
             check.Item("/oslkit/gas (geometry_msgs/Vector3Stamped)", "FAIL", "no publisher",
                        "start the node")]
    text = check.format_table(items, SimpleNamespace(seconds=3.0))
    lines = text.splitlines()
    assert lines[1].split() == ["what", "status", "value", "what", "to", "do"]
    assert lines[3].startswith("ROS master ") and lines[4].endswith("start the node")
    assert lines[-1] == ("FAIL: 1 required item(s) failed: "
                         "/oslkit/gas (geometry_msgs/Vector3Stamped)")
    assert check.exit_status(items) == 1 and check.exit_status(items[:1]) == 0
