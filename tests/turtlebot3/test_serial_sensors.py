"""The real serial sensors (``mq3_serial``, ``windsonic_serial``) reading real pseudo-terminals
that a writer thread feeds: readings, drop counters, ages, the frame maths, a vanished port."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit.errors import TrialAborted
from oslkit_plugins.turtlebot3.readings import OnStale

from oslkit.types import RobotState
from oslkit_plugins.turtlebot3.protocols import encode_mq3, encode_windsonic
from oslkit_plugins.turtlebot3.serial_link import DeviceError
from oslkit_plugins.turtlebot3.serial_sensors import MQ3SerialSensor, WindSonicSerialSensor

from serial_rig import TIMEOUT_S, FakeClock, Writer, split_at

IDS = np.arange(1)


def _state(x: float = 400.0, y: float = 0.0, heading: float = 0.0) -> RobotState:
    return RobotState(np.array([[x, y]]), np.array([heading]))


def _wait(sensor, predicate) -> None:
    assert sensor.link.wait_until(predicate, TIMEOUT_S), sensor.link.stats


MQ3_STREAM = b"".join([
    b"# oslkit mq3_reader v1 pin=A0 rate_hz=10\r\n",
    encode_mq3(0, 100),
    b"$MQ3,1,130,0*00\r\n",              # bad checksum
    b"$MQ3,2,1",                          # half a frame, cut by the next one
    encode_mq3(3, 150),
    b"\x00\xffline noise\r\n",            # garbage
    encode_mq3(4, 120, status=1),         # warming up
    encode_mq3(5, 0, status=2),           # ADC at a rail: the device reports an error
    encode_mq3(6, 400),
])


def test_mq3_serial_reads_the_latest_valid_frame_and_counts_drops(pty_pair, build_sensor):
    pair, clock = pty_pair("mq3"), FakeClock()
    sensor = build_sensor(MQ3SerialSensor, clock=clock, port=str(pair.port),
                          first_frame_timeout_s=0.0, baseline_counts=100.0)
    sensor.reset(1)
    writer = Writer(pair, split_at(MQ3_STREAM))
    writer.start()
    _wait(sensor, lambda: sensor.link.stats.frames == 3)
    stats = sensor.link.stats
    assert {k: v for k, v in stats.dropped.items() if v} == {
        "checksum": 1, "truncated": 1, "garbage": 1, "status": 1, "device_error": 1}
    assert (stats.gaps, stats.gap_frames) == (1, 2)  # 0 → 3: seq 1 and 2 never came valid
    out = sensor.read(_state(), 0, IDS)
    assert out["gas_adc_counts"][0] == 400.0
    assert out["concentration"][0] == 300.0 and out["concentration_norm"][0] == 0.5
    assert out["gas_age_s"][0] == 0.0 and out["gas_stale"][0] == 0.0
    assert np.isnan(out["concentration_ppm"][0])  # no calibrated gain
    clock.t += 2.0  # nothing new for 2 s: the trial ends (on_stale=abort, the default)
    with pytest.raises(TrialAborted, match=r"MQ-3 on .*mq3-port went quiet: its latest reading "
                                           r"is 2.00 s old \(max_age_s 0.5\)"):
        sensor.read(_state(), 1, IDS)
    assert "went quiet" in sensor.stale_reason()  # what the actuator's watchdog asks
    sensor.config.on_stale = OnStale.flag  # or: flagged, value kept
    out = sensor.read(_state(), 2, IDS)
    assert out["gas_age_s"][0] == 2.0 and out["gas_stale"][0] == 1.0
    assert out["concentration"][0] == 300.0
    assert sensor.stale_reason() is None
    writer.stop()


def test_mq3_serial_waits_for_the_first_frame_or_says_none_came(pty_pair, build_sensor):
    pair = pty_pair("silent")
    sensor = build_sensor(MQ3SerialSensor, port=str(pair.port), first_frame_timeout_s=0.5)
    writer = Writer(pair, repeat=lambda k: b"garbage\r\n" + encode_mq3(k, 100, status=1))
    writer.start()
    with pytest.raises(DeviceError, match=r"no valid frame from the MQ-3 on serial port .*silent"):
        sensor.reset(1)
    writer.stop()


def test_windsonic_serial_turns_the_sensor_frame_into_the_arena_frame(pty_pair, build_sensor):
    pair = pty_pair("ws")
    stream = b"".join([
        b"\x02Q,229,002.74,M,00,\x0316\r\n",          # the manual's example
        b"\x02Q,229,002.74,M,00,\x0399\r\n",          # bad checksum
        encode_windsonic(10, 1.0, status="04"),        # both axes failed
        encode_windsonic(10, 1.0, status="09"),        # ROM error
        b"\x02Q,0",                                    # half a frame
        encode_windsonic(90, 1.0),                     # from the North mark's right
    ])
    sensor = build_sensor(WindSonicSerialSensor, port=str(pair.port), remove_robot_motion=False,
                          first_frame_timeout_s=0.0)
    sensor.reset(1)  # open first: pyserial flushes what arrived before
    writer = Writer(pair, split_at(stream, seed=1))
    writer.start()
    _wait(sensor, lambda: sensor.link.stats.frames == 2)
    assert {k: v for k, v in sensor.link.stats.dropped.items() if v} == {
        "checksum": 1, "status": 1, "device_error": 1, "truncated": 1}
    # robot facing +x, North mark forward: a wind from the right (starboard, −y) blows to +y
    out = sensor.read(_state(heading=0.0), 0, IDS)
    np.testing.assert_allclose([out["wind_u"][0], out["wind_v"][0]], [0.0, 1.0], atol=1e-12)
    assert out["wind_direction_sensor_deg"][0] == 90.0 and out["wind_age_s"][0] < 30
    # the same reading on a robot facing +y: its right is +x, so the wind blows to −x
    out = sensor.read(_state(heading=np.pi / 2), 1, IDS)
    np.testing.assert_allclose([out["wind_u"][0], out["wind_v"][0]], [-1.0, 0.0], atol=1e-12)
    writer.stop()


def test_windsonic_serial_mount_offset_and_robot_motion(pty_pair, build_sensor):
    pair = pty_pair("ws2")
    # North mark to the robot's right (90° clockwise): "from 90" is from behind the robot
    sensor = build_sensor(WindSonicSerialSensor, port=str(pair.port), mount_offset_deg=90.0,
                          remove_robot_motion=True, dt_s=1.0, first_frame_timeout_s=0.0)
    sensor.reset(1)
    pair.write(encode_windsonic(90, 0.5))
    _wait(sensor, lambda: sensor.link.stats.frames == 1)
    out = sensor.read(_state(x=400.0), 0, IDS)  # at rest: the wind blows forward (+x)
    np.testing.assert_allclose([out["wind_u"][0], out["wind_v"][0]], [0.5, 0.0], atol=1e-12)
    # the robot moved 10 cm along +y in one 1-s step: its 0.1 m/s is added back to the
    # measured (apparent) wind
    out = sensor.read(_state(x=400.0, y=10.0), 1, IDS)
    np.testing.assert_allclose([out["wind_u"][0], out["wind_v"][0]], [0.5, 0.1], atol=1e-12)
    assert out["wind_speed_mps"][0] == pytest.approx(np.hypot(0.5, 0.1))


def test_windsonic_serial_calm_frame_gives_no_direction(pty_pair, build_sensor):
    pair = pty_pair("calm")
    sensor = build_sensor(WindSonicSerialSensor, port=str(pair.port), first_frame_timeout_s=0.0)
    sensor.reset(1)
    pair.write(b"\x02Q,,000.03,M,00,\x032D\r\n")
    _wait(sensor, lambda: sensor.link.stats.frames == 1)
    out = sensor.read(_state(), 0, IDS)
    assert np.isnan(out["wind_u"][0]) and np.isnan(out["wind_direction_sensor_deg"][0])
    assert out["wind_speed_mps"][0] == pytest.approx(0.03)


@pytest.mark.parametrize("cls,device", [(MQ3SerialSensor, "MQ-3"),
                                        (WindSonicSerialSensor, "WindSonic")])
def test_a_port_that_disappears_is_a_clean_error_naming_the_device(pty_pair, build_sensor,
                                                                   cls, device):
    pair = pty_pair("gone")
    sensor = build_sensor(cls, port=str(pair.port))
    frame = encode_mq3 if cls is MQ3SerialSensor else (lambda k, _: encode_windsonic(10, 1.0))
    writer = Writer(pair, repeat=lambda k: frame(k % 65536, 100))
    writer.start()
    sensor.reset(1)
    sensor.read(_state(), 0, IDS)
    pair.close()  # unplugged
    with pytest.raises(DeviceError, match=rf"the {device} on serial port .*gone-port stopped"):
        sensor.link.wait_until(lambda: False, TIMEOUT_S)
    with pytest.raises(DeviceError, match=rf"the {device} on serial port"):
        sensor.read(_state(), 1, IDS)
    writer.stop()


def test_a_missing_port_is_a_config_error(build_sensor, tmp_path):
    from oslkit.errors import ConfigError

    with pytest.raises(ConfigError, match=r"the MQ-3's serial port /dev/oslkit-nothing-here"):
        build_sensor(MQ3SerialSensor, port="/dev/oslkit-nothing-here")


def test_serial_sensors_pass_their_contract(make_session):
    """The contract check over the registered components (pyserial's loop:// port)."""
    from oslkit.testing import check_component

    session = make_session()
    for name in ("mq3_serial", "windsonic_serial"):
        check_component(session, "sensor", name)
