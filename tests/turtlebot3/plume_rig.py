"""The simulated sensor rig of the end-to-end test: the arena twin's filament plume, sampled at a
simulated Turtlebot3's pose, written as WindSonic and MQ-3 serial frames into pseudo-terminals.

``python plume_rig.py --mq3 PATH --windsonic PATH [--start X Y HEADING_DEG] [--ns NS]
[--mq3-hz 10] [--windsonic-hz 4] [--log FILE] [--ros 1|2] [--domain-id N] [--localhost-only]
[OVERRIDE …]``

A ROS node of its own (a subprocess: rospy runs one node per process, and a process runs one
ROS) that follows ``/clock`` (``use_sim_time``) and subscribes ``/odom`` of the simulated base
(``sim_turtlebot.py``), through the transport interface (``Ros1Transport`` or
``Ros2Transport``). ``--ros 1`` (default) finds the master in ``ROS_MASTER_URI``; ``--ros 2``
joins the domain ``--domain-id`` (default: ``ROS_DOMAIN_ID``) with the discovery range the
environment gives, or localhost only with ``--localhost-only`` (the tests' ROS 2 environment
already says so: ros2_fixtures.py). The
base starts at odom (0, 0, 0), which stands at the arena pose ``--start`` (map units and degrees;
default the arena's first start S1 = (640, 0) facing the fan, 180°): odom x is the robot's
forward axis at the start, so there odom +x is arena −x. The rig knows the robot's true pose from
there, as a room's ground truth would; the run under test only knows its own odometry.

What it writes is what the simulated run (``+setup=arena``) reads, through the **same models**:
the composed ``+setup=arena`` config (plus any ``OVERRIDE``) builds the ``arena`` filament plume
(``plume_source``, dt_s = 1 s: the plume's step is ``floor(sim time / dt_s)``) and the simulated
``mq3`` and ``windsonic`` sensors (``plugins/turtlebot3/sensor_models.py``) on it, built here
with dt_s = their output period, so the MQ-3's lag, baseline, noise and ADC and the
WindSonic's noise, resolution, calm threshold and apparent wind (the robot's heading and its own
motion, :mod:`~oslkit_plugins.turtlebot3.frames`) are the models' own. The MQ-3's raw counts
become ``$MQ3,…`` lines (``encode_mq3``) and the WindSonic's direction (where the wind comes
from, clockwise from the robot's front, whole degrees; blank when calm) and speed become Gill
polar frames (``encode_windsonic``), at ``--mq3-hz`` and ``--windsonic-hz`` of sim time (the
sketch's 10 Hz, the WindSonic's fastest 4 Hz). Each sample is taken at its scheduled sim time,
with the pose interpolated between the odometry messages' stamps around it, so a rig that runs
late on a loaded machine writes late frames (the samples it owes, in a burst), not wrong ones.

stdout: ``READY`` once the plume is built, the ports are open, ``/clock`` runs and the first
pose came. ``--log``: one JSON line per sample (sim time, true arena pose, plume step, the true
concentration and what was written), for the test's assertions (the robot never crossed the
geofence, …). SIGTERM or SIGINT ends it cleanly (the log is flushed).
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from typing import Any, Optional

import numpy as np
from omegaconf import OmegaConf

from oslkit.app import compose
from oslkit.config import component_config
from oslkit.interfaces import BuildContext
from oslkit.session import Session
from oslkit.types import RobotState
from oslkit_plugins.turtlebot3.protocols import encode_mq3, encode_windsonic
from oslkit_plugins.turtlebot3.ros import (Ros1Settings, Ros1Transport, Ros2Settings,
                                           Ros2Transport)
from oslkit_plugins.turtlebot3.ros.transport import Transport
from oslkit_plugins.turtlebot3.sim_base import topic_in

#: the MQ-3 reader sketch's banner after a reset (a comment line: neither a frame nor a drop)
MQ3_BANNER = b"# oslkit mq3_reader v1 pin=A0 rate_hz=10 preheat_s=0 (plume_rig)\r\n"


#: a rig that fell behind its schedule (a loaded machine) writes the samples it owes, each for its
#: own time, in a burst, as far back as this (sim seconds); further back it resumes from now
MAX_BEHIND_S = 5.0


class PoseHistory:
    """The latest odometry poses (stamp, x m, y m, yaw rad), and the pose at any stamp between
    them (linear; the yaw along the shorter way round)."""

    def __init__(self, keep: int = 256) -> None:
        self._lock = threading.Lock()
        self._poses: deque[tuple[float, float, float, float]] = deque(maxlen=keep)

    def add(self, stamp: float, x: float, y: float, yaw: float) -> None:
        with self._lock:
            if self._poses and stamp < self._poses[-1][0]:
                return  # out of order: keep the history sorted
            self._poses.append((stamp, x, y, yaw))

    def __len__(self) -> int:
        return len(self._poses)

    def at(self, t: float) -> Optional[tuple[float, float, float]]:
        with self._lock:
            poses = list(self._poses)
        if not poses:
            return None
        stamps = [p[0] for p in poses]
        i = bisect.bisect_right(stamps, t)
        if i == 0:
            return poses[0][1:]
        if i == len(poses):
            return poses[-1][1:]  # the newest: the base has not said more yet
        (t0, x0, y0, a0), (t1, x1, y1, a1) = poses[i - 1], poses[i]
        f = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
        da = math.atan2(math.sin(a1 - a0), math.cos(a1 - a0))
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0), a0 + f * da


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Rig:
    """The plume, the two sensor models and the arena pose of the odometry frame."""

    def __init__(self, overrides: list[str], start: tuple[float, float, float],
                 mq3_hz: float, windsonic_hz: float, seed: int) -> None:
        cfg = compose(["+setup=arena", "output.progress=false", *overrides])
        session = Session(cfg)
        self.session = session
        self.plume = session.build("plume_source")
        self.world = session.build("world")
        self.dt_s = float(cfg.dt_s)
        self.unit_m = float(self.world.area.unit_m)
        self.start_xy = np.array(start[:2], dtype=np.float64)
        self.start_heading = math.radians(start[2])
        components = {"plume_source": self.plume, "world": self.world}

        def sensor(slot: str, rate_hz: float, k: int) -> Any:
            cls, config = component_config(OmegaConf.select(cfg, slot), "sensor", slot,
                                           session.registry)
            ctx = BuildContext(slot=slot, rng=np.random.default_rng([seed, k]),
                               dt_s=1.0 / rate_hz, components=dict(components))
            built = cls(config, ctx)
            built.reset(1)
            return built

        self.mq3 = sensor("sensors.chemical", mq3_hz, 1)
        self.windsonic = sensor("sensors.anemometer", windsonic_hz, 2)
        self.ids = np.array([0])

    def arena_pose(self, odom: tuple[float, float, float]) -> tuple[np.ndarray, float]:
        """(position (1, 2) map units, heading rad) of an odometry pose."""
        x, y, yaw = odom
        c, s = math.cos(self.start_heading), math.sin(self.start_heading)
        px = self.start_xy[0] + (c * x - s * y) / self.unit_m
        py = self.start_xy[1] + (s * x + c * y) / self.unit_m
        heading = math.atan2(math.sin(self.start_heading + yaw), math.cos(self.start_heading + yaw))
        return np.array([[px, py]]), heading

    def step_at(self, t: float) -> int:
        return max(0, int(math.floor(t / self.dt_s + 1e-9)))

    def gas(self, state: RobotState, step: int) -> dict[str, float]:
        out = self.mq3.read(state, step, self.ids)
        return {"counts": int(out["gas_adc_counts"][0]),
                "c_true": float(self.plume.concentration(state.position, step)[0])}

    def wind(self, state: RobotState, step: int) -> dict[str, Any]:
        out = self.windsonic.read(state, step, self.ids)
        direction = float(out["wind_direction_sensor_deg"][0])
        return {"from_deg": None if math.isnan(direction) else int(round(direction)) % 360,
                "speed_mps": float(out["wind_speed_mps"][0])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mq3", required=True, help="the MQ-3 pty end to write into")
    parser.add_argument("--windsonic", required=True, help="the WindSonic pty end to write into")
    parser.add_argument("--start", type=float, nargs=3, default=(640.0, 0.0, 180.0),
                        metavar=("X", "Y", "HEADING_DEG"),
                        help="the arena pose of odom (0, 0, 0): map units, degrees")
    parser.add_argument("--ns", default="", help="the base's namespace (/NS/odom)")
    parser.add_argument("--mq3-hz", type=float, default=10.0)
    parser.add_argument("--windsonic-hz", type=float, default=4.0)
    parser.add_argument("--seed", type=int, default=0, help="the sensors' noise")
    parser.add_argument("--log", default="", help="append one JSON line per sample here")
    parser.add_argument("--ros", type=int, choices=(1, 2), default=1, help="ROS 1 or ROS 2")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS 2: the domain (default: ROS_DOMAIN_ID, else 0)")
    parser.add_argument("--localhost-only", action="store_true", default=None,
                        help="ROS 2: discover nodes on this machine only (default: as the "
                             "environment says)")
    parser.add_argument("overrides", nargs="*", help="more overrides for the +setup=arena config")
    args = parser.parse_args()

    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())

    rig = Rig(list(args.overrides), tuple(args.start), args.mq3_hz, args.windsonic_hz, args.seed)
    rig.plume.concentration(np.array([[0.0, 0.0]]), 0)  # the warm-up, before the clock matters

    transport: Transport
    if args.ros == 2:
        transport = Ros2Transport(Ros2Settings(node_name="plume_rig", use_sim_time=True,
                                               ros_domain_id=args.domain_id,
                                               localhost_only=args.localhost_only),
                                  by="the plume rig")
    else:
        transport = Ros1Transport(Ros1Settings(node_name="plume_rig", use_sim_time=True),
                                  by="the plume rig")
    transport.connect()
    poses = PoseHistory()

    def on_odom(msg: Any) -> None:
        p = msg.pose.pose
        poses.add(transport.seconds(msg.header.stamp), p.position.x, p.position.y,
                  _yaw(p.orientation))

    transport.subscribe(topic_in(args.ns, "/odom"), "nav_msgs/Odometry", on_odom)
    fds = {name: os.open(path, os.O_RDWR | os.O_NOCTTY)
           for name, path in (("mq3", args.mq3), ("windsonic", args.windsonic))}
    log = open(args.log, "a", encoding="utf-8") if args.log else None
    deadline = time.monotonic() + 30.0
    while (len(poses) == 0 or transport.now_s() == 0.0) and not stop.is_set():
        if time.monotonic() > deadline:
            print("no /odom or /clock within 30 s", file=sys.stderr, flush=True)
            return 1
        time.sleep(0.01)
    os.write(fds["mq3"], MQ3_BANNER)
    print("READY", flush=True)

    periods = {"mq3": 1.0 / args.mq3_hz, "windsonic": 1.0 / args.windsonic_hz}
    t0 = transport.now_s()
    due = {name: math.ceil(t0 / p) * p for name, p in periods.items()}
    seq = 0
    try:
        while not stop.is_set():
            now = transport.now_s()
            # the earliest due sample first, at its own time (the pose interpolated there)
            name = min(due, key=due.get)
            t = due[name]
            if now < t or poses.at(t) is None:
                time.sleep(0.002)
                continue
            if now - t > MAX_BEHIND_S:  # far behind (a long stall): resume from now
                t = math.floor(now / periods[name]) * periods[name]
            due[name] = t + periods[name]
            position, heading = rig.arena_pose(poses.at(t))
            state = RobotState(position, np.array([heading]))
            step = rig.step_at(t)
            row: dict[str, Any] = {"t": round(t, 4), "device": name,
                                   "x": round(float(position[0, 0]), 2),
                                   "y": round(float(position[0, 1]), 2),
                                   "heading_deg": round(math.degrees(heading), 2), "step": step}
            if name == "mq3":
                sample = rig.gas(state, step)
                frame = encode_mq3(seq, sample["counts"])
                seq += 1
            else:
                sample = rig.wind(state, step)
                frame = encode_windsonic(sample["from_deg"], sample["speed_mps"])
            try:
                os.write(fds[name], frame)
            except OSError:  # the pty pair went away (the test's teardown)
                break
            if log is not None:
                row.update(sample)
                log.write(json.dumps(row) + "\n")
    finally:
        if log is not None:
            log.close()
        for fd in fds.values():
            os.close(fd)
        transport.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
