"""The bench mode from the command line: a run with both serial sensors, ``hardware
calibrate-mq3`` (whose file the sensor then uses) and ``hardware log``, over socat ptys."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import yaml

from oslkit.types import RobotState
from oslkit_plugins.turtlebot3.protocols import encode_mq3, encode_windsonic
from oslkit_plugins.turtlebot3.serial_sensors import MQ3SerialSensor
from serial_rig import TIMEOUT_S, Writer


def test_a_bench_run_with_both_serial_sensors_completes(pty_pair, run_cli, tmp_path):
    gas, wind = pty_pair("mq3"), pty_pair("ws")
    writers = [Writer(gas, repeat=lambda k: encode_mq3(k % 65536, 100 + k % 50)),
               Writer(wind, repeat=lambda k: encode_windsonic(90, 0.6))]
    for w in writers:
        w.start()
    code, out, err = run_cli(
        "world=map", "plume_source=none", "sensor@sensors.chemical=mq3_serial",
        "sensor@sensors.anemometer=windsonic_serial", f"sensors.chemical.port={gas.port}",
        f"sensors.anemometer.port={wind.port}", "sensors.anemometer.remove_robot_motion=false",
        "sensors.chemical.first_frame_timeout_s=20", "sensors.anemometer.first_frame_timeout_s=20",
        "episode.trials=1", "episode.time_limit_s=20", "output.progress=false",
        "hydra.run.dir=bench", timeout=TIMEOUT_S * 4)
    for w in writers:
        w.stop()
    assert code == 0, err
    steps = (tmp_path / "bench" / "steps.csv").read_text().splitlines()
    assert len(steps) > 1 and "wind_u" in steps[0]
    log = (tmp_path / "bench" / "oslkit.log").read_text()
    assert "MQ-3 on " in log and "WindSonic on " in log  # the counters at the end


def test_a_bench_run_on_a_missing_port_is_one_line(run_cli):
    code, out, err = run_cli("world=map", "plume_source=none",
                             "sensor@sensors.chemical=mq3_serial",
                             "sensors.chemical.port=/dev/oslkit-not-plugged-in",
                             "sensor@sensors.anemometer=windsonic_serial",
                             "sensors.anemometer.port=loop://", "output.progress=false")
    assert code == 2  # the sensor is built when the run starts: the log line is on stdout
    assert "the MQ-3's serial port /dev/oslkit-not-plugged-in does not exist" in out + err
    assert "Traceback" not in out + err


def test_calibrate_mq3_writes_a_file_the_sensor_then_uses(pty_pair, cli_environ, tmp_path,
                                                          build_sensor):
    pair = pty_pair("cal")
    level = {"counts": 100}
    writer = Writer(pair, repeat=lambda k: encode_mq3(k % 65536, level["counts"]))
    writer.start()
    out_file = tmp_path / "mq3_calibration.yaml"
    proc = subprocess.Popen(
        [sys.executable, "-m", "oslkit", "hardware", "calibrate-mq3", "--port", str(pair.port),
         "--clean-air-s", "1", "--reference-ppm", "200", "--reference-s", "1", "--settle-s",
         "0.5", "--out", str(out_file)],
        cwd=tmp_path, env=cli_environ, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:  # the prompt is the event: expose the sensor, press Enter
            if "press Enter" in line:
                break
        level["counts"] = 300
        proc.stdin.write("\n")
        proc.stdin.flush()
        rest, err = proc.communicate(timeout=TIMEOUT_S * 2)
    finally:
        if proc.poll() is None:
            proc.kill()
        writer.stop()
    assert proc.returncode == 0, err
    assert f"wrote {out_file}" in rest
    cal = yaml.safe_load(out_file.read_text())
    assert cal["baseline_counts"] == 100.0 and cal["reference_counts"] == 300.0
    assert cal["gain_counts_per_ppm"] == 1.0 and cal["reference_ppm"] == 200.0
    assert not list(tmp_path.glob(".mq3_calibration.yaml.*"))  # no temporary left over

    sensor = build_sensor(MQ3SerialSensor, port=str(pair.port), calibration=str(out_file),
                          first_frame_timeout_s=0.0, baseline_counts=0.0)
    sensor.reset(1)
    pair.write(encode_mq3(0, 350))
    assert sensor.link.wait_until(lambda: sensor.link.stats.frames >= 1, TIMEOUT_S)
    out = sensor.read(RobotState(np.zeros((1, 2)), np.zeros(1)), 0, np.arange(1))
    assert out["concentration"][0] == 250.0 and out["concentration_ppm"][0] == 250.0


def test_a_bad_calibration_file_is_one_line(run_cli, tmp_path):
    bad = tmp_path / "cal.yaml"
    bad.write_text("gain_counts_per_ppm: 2\n")
    code, out, err = run_cli("world=map", "plume_source=none",
                             "sensor@sensors.chemical=mq3_serial", "sensors.chemical.port=loop://",
                             f"sensors.chemical.calibration={bad}",
                             "sensor@sensors.anemometer=windsonic_serial",
                             "sensors.anemometer.port=loop://", "output.progress=false")
    assert code == 2 and "has no baseline_counts" in out + err
    assert "Traceback" not in out + err


def test_hardware_log_prints_frames_and_counters(pty_pair, run_cli):
    pair = pty_pair("log")
    writer = Writer(pair, repeat=lambda k: encode_windsonic(k % 360, 1.0)
                    + (b"junk\r\n" if k == 3 else b""))
    writer.start()
    code, out, err = run_cli("hardware", "log", "--device", "windsonic", "--port",
                             str(pair.port), "--duration-s", "1.5", cache=False,
                             timeout=TIMEOUT_S)
    writer.stop()
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "time_s,unit_id,direction_deg,speed,units,speed_mps,status"
    assert len(lines) > 3 and lines[1].split(",")[1] == "Q"
    assert "WindSonic on " in err and "frames=" in err


def test_hardware_log_on_a_missing_port_is_one_line(run_cli):
    code, out, err = run_cli("hardware", "log", "--device", "mq3", "--port", "/dev/oslkit-no",
                             cache=False)
    assert code == 2 and "cannot open the MQ-3's serial port '/dev/oslkit-no'" in err
    assert "Traceback" not in err
