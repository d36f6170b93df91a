"""The real sensors' raw frames on disk (``run_dir/frames/<device>.csv``, frame_log.py): serial
sensors on socat pseudo-terminals in a Session that is interrupted, the ROS sensors on a real
rosmaster, ``record_frames=false``, no run folder; and the reader."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from oslkit.hookspecs import hookimpl
from oslkit.types import RobotState
from oslkit_plugins.turtlebot3.frame_log import FLUSH_S, read_frames, unescape_raw
from oslkit_plugins.turtlebot3.protocols import encode_mq3, encode_windsonic

from sensor_node_rig import wait_until
from serial_rig import TIMEOUT_S, Writer, split_at

GAS_A = [
    b"# oslkit mq3_reader v1 pin=A0 rate_hz=10\r\n",   # a comment: neither a frame nor a drop
    encode_mq3(0, 100),
    b"$MQ3,1,130,0*00\r\n",                            # checksum
    b"$MQ3,2,1",                                       # cut short by the next frame: truncated
    encode_mq3(3, 150),
    b"\x00\xffline noise\r\n",                         # garbage
    encode_mq3(4, 120, status=1),                      # warming up: status
    encode_mq3(5, 0, status=2),                        # ADC at a rail: device_error
    encode_mq3(6, 400),
]
GAS_B = [encode_mq3(7, 200), b"noise"]                 # the run stops inside this garbage
WIND_A = [
    b"\x02Q,229,002.74,M,00,\x0316\r\n",               # the manual's example
    b"\x02Q,229,002.74,M,00,\x0399\r\n",               # checksum
    encode_windsonic(10, 1.0, status="04"),            # both axes failed: status
    b"\x02Q,0",                                        # cut short: truncated
    b"\x02Q,,000.03,M,00,\x032D\r\n",                  # calm: no direction
    encode_windsonic(90, 1.5, units="N"),              # knots
]


def _serial_session(make_session, run_dir, gas_port, wind_port, *overrides):
    return make_session("world=map", "plume_source=none", "episode.trials=1",
                        "episode.batch_size=1",
                        "sensor@sensors.chemical=mq3_serial", f"sensors.chemical.port={gas_port}",
                        "sensors.chemical.first_frame_timeout_s=0",
                        "sensor@sensors.anemometer=windsonic_serial",
                        f"sensors.anemometer.port={wind_port}",
                        "sensors.anemometer.first_frame_timeout_s=0",
                        "sensors.anemometer.remove_robot_motion=false",
                        # the test feeds frames at its own pace: old readings are flagged only
                        "sensors.chemical.on_stale=flag", "sensors.anemometer.on_stale=flag",
                        *overrides, run_dir=run_dir)


def _write(pair, chunks, seed=0) -> None:
    writer = Writer(pair, split_at(b"".join(chunks), seed=seed))
    writer.start()
    assert writer.done.wait(TIMEOUT_S)


def _wait_parsed(sensor, frames: int, dropped: int) -> None:
    stats = sensor.link.stats
    assert sensor.link.wait_until(lambda: stats.frames == frames
                                  and stats.total_dropped == dropped, TIMEOUT_S), stats


def _rows(path: Path) -> int:
    return len(read_frames(path)["recv_time_s"]) if path.exists() else 0


class _Script:
    """An observer that feeds the ports when the episode starts (the ports are open by then)
    and after step 0, waits until the sensors parsed it, and then stops the run with Ctrl-C."""

    def __init__(self, session, gas_pty, wind_pty, run_dir: Path) -> None:
        self.session, self.gas_pty, self.wind_pty, self.run_dir = session, gas_pty, wind_pty, run_dir
        self.observed: dict[int, dict[str, float]] = {}

    def sensor(self, key: str):
        return self.session.pipeline.sensors[key]

    @hookimpl
    def on_episode_start(self):
        _write(self.gas_pty, GAS_A)
        _write(self.wind_pty, WIND_A, seed=1)
        _wait_parsed(self.sensor("chemical"), 3, 5)
        _wait_parsed(self.sensor("anemometer"), 3, 3)
        # on disk while the run goes on (flushed every FLUSH_S), not only at its end
        wait_until(lambda: _rows(self.run_dir / "frames" / "mq3.csv") == 8
                   and _rows(self.run_dir / "frames" / "windsonic.csv") == 6,
                   "the frames on disk before the run ends")

    @hookimpl
    def on_step_end(self, step, observation):
        self.observed[step] = {k: float(observation.channels[k][0])
                               for k in ("gas_adc_counts", "wind_speed_sensor_mps")}
        _write(self.gas_pty, GAS_B, seed=2)
        _wait_parsed(self.sensor("chemical"), 4, 6)
        raise KeyboardInterrupt


def test_serial_sensors_record_every_frame_and_keep_them_when_the_run_is_interrupted(
        make_session, pty_pair, tmp_path):
    gas_pty, wind_pty = pty_pair("mq3"), pty_pair("windsonic")
    run_dir = tmp_path / "run"
    session = _serial_session(make_session, run_dir, gas_pty.port, wind_pty.port)
    script = _Script(session, gas_pty, wind_pty, run_dir)
    session.pm.register(script)
    with pytest.raises(KeyboardInterrupt):
        session.run_trials()
    # the bad frames did not become readings: step 0 read the last good ones
    assert script.observed == {0: {"gas_adc_counts": 400.0,
                                   "wind_speed_sensor_mps": pytest.approx(1.5 * 1852 / 3600)}}
    session.close()  # what the CLI does on every way out

    gas = read_frames(run_dir / "frames" / "mq3.csv")
    assert list(gas) == ["recv_time_s", "stamp_s", "batch", "step", "valid", "reason", "seq",
                         "adc_counts", "status", "raw"]
    assert gas["reason"].tolist() == ["", "checksum", "truncated", "", "garbage", "status",
                                      "device_error", "", "", "garbage"]
    assert gas["valid"].tolist() == [1, 0, 0, 1, 0, 0, 0, 1, 1, 0]
    # the last step read before it came: none (−1) in this batch, then step 0
    assert gas["step"].tolist() == [-1] * 8 + [0] * 2
    assert gas["batch"].tolist() == [0] * 10
    valid = gas["valid"] == 1
    assert gas["seq"][valid].tolist() == [0, 3, 6, 7]
    assert gas["adc_counts"][valid].tolist() == [100, 150, 400, 200]
    np.testing.assert_array_equal(gas["status"], [0, np.nan, np.nan, 0, np.nan, 1, 2, 0, 0,
                                                  np.nan])
    assert [unescape_raw(r) for r in gas["raw"]] == [
        encode_mq3(0, 100)[:-2], b"$MQ3,1,130,0*00", b"$MQ3,2,1", encode_mq3(3, 150)[:-2],
        b"\x00\xffline noise", encode_mq3(4, 120, status=1)[:-2],
        encode_mq3(5, 0, status=2)[:-2], encode_mq3(6, 400)[:-2], encode_mq3(7, 200)[:-2],
        b"noise"]
    assert gas["raw"][4] == "\\x00\\xffline noise"  # escaped: one printable line per frame
    assert np.isnan(gas["stamp_s"]).all()  # serial frames carry no stamp of their own
    assert (np.diff(gas["recv_time_s"]) >= 0).all()

    wind = read_frames(run_dir / "frames" / "windsonic.csv")
    assert wind["reason"].tolist() == ["", "checksum", "status", "truncated", "", ""]
    assert wind["step"].tolist() == [-1] * 6
    ok = wind["valid"] == 1
    np.testing.assert_array_equal(wind["direction_deg"][ok], [229, np.nan, 90])
    np.testing.assert_allclose(wind["speed"][ok], [2.74, 0.03, 1.5])
    assert wind["units"][ok].tolist() == ["M", "M", "N"]
    np.testing.assert_allclose(wind["speed_mps"][ok], [2.74, 0.03, 1.5 * 1852 / 3600])
    # from the mark's right (90°), the air blows toward its left: +y (REP 103), as on the topic
    np.testing.assert_allclose([wind["x_mps"][ok][2], wind["y_mps"][ok][2]],
                               [0.0, 1.5 * 1852 / 3600], atol=1e-12)
    assert np.isnan(wind["x_mps"][ok][1]) and np.isnan(wind["y_mps"][ok][1])
    assert wind["status"][2] == 4  # the status drop keeps its code
    assert unescape_raw(wind["raw"][0]) == b"\x02Q,229,002.74,M,00,\x0316"


def test_record_frames_false_and_no_run_dir_write_nothing(make_session, pty_pair, tmp_path,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may appear in the working folder either
    run_dir = tmp_path / "run"
    cases = {"record_frames=false": (run_dir, ("sensors.chemical.record_frames=false",
                                               "sensors.anemometer.record_frames=false")),
             "no run_dir": (None, ())}
    for k, (what, (folder, overrides)) in enumerate(cases.items()):
        gas_pty, wind_pty = pty_pair(f"mq3-{k}"), pty_pair(f"windsonic-{k}")
        session = _serial_session(make_session, folder, gas_pty.port, wind_pty.port, *overrides)
        gas, wind = session.pipeline.sensors["chemical"], session.pipeline.sensors["anemometer"]
        for sensor in (gas, wind):
            sensor.reset(1)
        _write(gas_pty, [encode_mq3(1, 300), b"$MQ3,1,130,0*00\r\n"])
        _write(wind_pty, [encode_windsonic(90, 1.0)])
        _wait_parsed(gas, 1, 1)
        _wait_parsed(wind, 1, 0)
        assert gas.frames is None and wind.frames is None, what
        session.close()
    assert not list(tmp_path.rglob("frames")) and not list(tmp_path.rglob("*.csv"))


def test_one_sensor_on_one_off(make_session, pty_pair, tmp_path):
    gas_pty, wind_pty = pty_pair("mq3"), pty_pair("windsonic")
    run_dir = tmp_path / "run"
    session = _serial_session(make_session, run_dir, gas_pty.port, wind_pty.port,
                              "sensors.chemical.record_frames=false")
    gas, wind = session.pipeline.sensors["chemical"], session.pipeline.sensors["anemometer"]
    for sensor in (gas, wind):
        sensor.reset(1)
    _write(wind_pty, [encode_windsonic(90, 1.0)])
    _wait_parsed(wind, 1, 0)
    session.close()
    assert sorted(p.name for p in (run_dir / "frames").iterdir()) == ["windsonic.csv"]
    assert read_frames(run_dir / "frames" / "windsonic.csv")["step"].tolist() == [-1]


# ------------------------------------------------------------------ ROS 1
def _ros_session(make_session, ros_master, run_dir, *overrides):
    return make_session("platform=ros1", f"platform.master_uri={ros_master.uri}",
                        "platform.use_sim_time=false", "platform.node_name=oslkit_test",
                        "world=map", "plume_source=none",
                        "sensor@sensors.chemical=mq3_ros", "sensors.chemical.topic=/frames/gas",
                        "sensors.chemical.first_frame_timeout_s=0",
                        "sensor@sensors.anemometer=windsonic_ros",
                        "sensors.anemometer.topic=/frames/wind",
                        "sensors.anemometer.first_frame_timeout_s=0", *overrides, run_dir=run_dir)


def test_ros_sensors_record_what_arrived(make_session, ros_master, ros_transport, tmp_path):
    run_dir = tmp_path / "run"
    session = _ros_session(make_session, ros_master, run_dir,
                           "sensors.anemometer.use_header_stamp=false")
    gas, wind = session.pipeline.sensors["chemical"], session.pipeline.sensors["anemometer"]
    Vector3Stamped = ros_transport.message("geometry_msgs/Vector3Stamped")
    pubs = {"gas": ros_transport.publisher("/frames/gas", Vector3Stamped),
            "wind": ros_transport.publisher("/frames/wind", Vector3Stamped)}
    sent: dict[str, list] = {"gas": [], "wind": []}

    def publish(topic: str, x: float, y: float) -> None:
        msg = Vector3Stamped()
        msg.header.stamp = ros_transport.stamp()
        msg.header.frame_id = "test"
        msg.vector.x, msg.vector.y = x, y
        sent[topic].append(msg.header.stamp.to_sec())
        pubs[topic].publish(msg)

    state, ids = RobotState(np.array([[400.0, 0.0]]), np.array([0.0])), np.arange(1)
    try:
        with session.pipeline.platform:
            for sensor in (gas, wind):
                sensor.reset(1)
            wait_until(lambda: gas._subscription.publisher_count() >= 1
                       and wind._subscription.publisher_count() >= 1
                       and all(p.subscriber_count() >= 1 for p in pubs.values()),
                       "the sensors' subscriptions")
            gas.read(state, 0, ids)
            wind.read(state, 0, ids)
            publish("gas", 300.0, 1.0)
            publish("gas", 250.0, 2.0)
            publish("wind", 0.0, 2.0)            # from the mark's right, 2 m/s
            publish("wind", math.nan, math.nan)  # calm
            wait_until(lambda: gas._fetch()[0] is not None and gas._fetch()[0].seq == 2
                       and wind._fetch()[0] is not None and wind._fetch()[0].direction_deg is None,
                       "the messages")
            gas.read(state, 1, ids)
            publish("gas", 260.0, 3.0)
            wait_until(lambda: gas._fetch()[0].seq == 3, "the third gas message")
            now = session.pipeline.platform.now_s()
    finally:
        for pub in pubs.values():
            pub.close()
        session.close()

    g = read_frames(run_dir / "frames" / "mq3.csv")
    assert g["seq"].tolist() == [1, 2, 3] and g["adc_counts"].tolist() == [300.0, 250.0, 260.0]
    assert g["step"].tolist() == [0, 0, 1] and g["batch"].tolist() == [0, 0, 0]
    assert g["valid"].tolist() == [1, 1, 1] and g["reason"].tolist() == ["", "", ""]
    np.testing.assert_allclose(g["stamp_s"], sent["gas"])  # the header stamps, as sent
    assert (g["recv_time_s"] >= g["stamp_s"] - 1e-6).all() and (g["recv_time_s"] <= now).all()
    assert np.isnan(g["status"]).all() and g["raw"].tolist() == ["", "", ""]

    w = read_frames(run_dir / "frames" / "windsonic.csv")
    np.testing.assert_allclose(w["stamp_s"], sent["wind"])  # also with use_header_stamp=false
    np.testing.assert_allclose(w["x_mps"][:1], [0.0], atol=1e-12)
    np.testing.assert_allclose(w["y_mps"][:1], [2.0])
    np.testing.assert_allclose(w["direction_deg"][:1], [90.0])
    np.testing.assert_allclose(w["speed_mps"][:1], [2.0])
    assert np.isnan(w["direction_deg"][1]) and np.isnan(w["x_mps"][1])
    assert w["step"].tolist() == [0, 0]


def test_ros_sensor_with_record_frames_false_writes_nothing(make_session, ros_master,
                                                            ros_transport, tmp_path):
    run_dir = tmp_path / "run"
    session = _ros_session(make_session, ros_master, run_dir,
                           "sensors.chemical.record_frames=false",
                           "sensors.anemometer.record_frames=false")
    try:
        with session.pipeline.platform:
            for sensor in session.pipeline.sensors.values():
                sensor.reset(1)
                assert sensor._subscription is not None and sensor.frames is None
    finally:
        session.close()
    assert not (run_dir / "frames").exists()


# ------------------------------------------------------------------ the file on its own
def test_a_frame_log_flushes_within_its_period_and_reads_back(tmp_path):
    from oslkit_plugins.turtlebot3.frame_log import FrameLog, escape_raw

    log = FrameLog(tmp_path / "f.csv", ("recv_time_s", "seq", "reason", "raw"))
    try:
        log.write((1.5, 7, None, escape_raw(b"\x02a,b\\\x03\r\n")))
        log.write((2.0, None, "garbage", ""))
        # not closed: on disk within FLUSH_S (what a killed run keeps)
        wait_until(lambda: _rows(tmp_path / "f.csv") == 2, "the rows on disk",
                   timeout_s=max(10 * FLUSH_S, TIMEOUT_S))
        got = read_frames(tmp_path / "f.csv")
    finally:
        log.close()
    log.write((3.0, 1, None, ""))  # after close: ignored
    assert got["seq"].dtype == np.float64 and np.isnan(got["seq"][1])
    assert unescape_raw(got["raw"][0]) == b"\x02a,b\\\x03"
    assert got["reason"].tolist() == ["", "garbage"]
    with open(tmp_path / "f.csv", "a") as fh:
        fh.write("4.0,1")  # a row cut short by a crash
    assert len(read_frames(tmp_path / "f.csv")["recv_time_s"]) == 2


def test_two_sensors_of_one_device_get_two_files(tmp_path):
    from oslkit_plugins.turtlebot3.frame_log import FrameLog

    first = FrameLog.for_sensor(tmp_path, "mq3", "sensors.chemical", ("recv_time_s",))
    second = FrameLog.for_sensor(tmp_path, "mq3", "sensors.chemical2", ("recv_time_s",))
    first.close()
    second.close()
    assert (first.path.name, second.path.name) == ("mq3.csv", "mq3-chemical2.csv")
    third = FrameLog.for_sensor(tmp_path, "mq3", "x", ("a",))
    third.close()
    assert third.path.name == "mq3.csv"  # free again once closed
