"""ROS 2 processes that the ROS 2 tests start (a test process runs one ROS, and the suite's is
ROS 1: see ros2_fixtures.py). Each joins the domain in ``ROS_DOMAIN_ID`` with the discovery
range its environment gives (the tests: localhost only), prints ``READY`` when it is up, then
JSON lines; most read commands from stdin and end at its end.

``echo``: subscribes ``/cmd_vel`` (Twist) and answers each with a nav_msgs/Odometry on
``/odom`` carrying it, through :class:`Ros2Transport`.

``probe SPEC``: a node of the test's own: SPEC (JSON) ``{"subscribe": [[topic, type], …],
"publish": [[topic, type], …]}``. Every message received is a line ``{"topic", "msg", "t"}``
(``msg`` as nested fields, ``t`` this machine's monotonic clock); stdin commands:
``pub TOPIC FIELDS`` (FIELDS as JSON, nested) publishes one message (``{"sent": TOPIC, "t"}``),
``count`` prints ``{"publishers": {topic: n}, "subscribers": {topic: n}}``.

``clock DT_S STEPS CLOCK_TIMEOUT_S``: a ``ros`` platform (version 2) with ``use_sim_time``;
after a line on stdin, runs ``wait_for_step`` for steps 0…STEPS-1, one JSON line per step (``step``, ``time_s``,
``now_s``), or ``{"stalled": message}`` when ``/clock`` stops.

``wall``: the platform on the wall clock: dt 0.1 s, a slow step, a new episode; one JSON line
of what it measured.

``contract``: ``platform=ros2`` built by a Session passes ``oslkit.testing.check_platform``;
the message names resolve as ROS names them; one JSON line.

``actuator NS SETTINGS``: the ``turtlebot3`` actuator (SETTINGS: JSON) on a ``ros2`` platform
driving robot ``NS``; stdin: ``reset X Y HEADING``, ``apply HEADING SPEED [N]`` (N steps, or
until an error; a state line each), ``stop``, ``close``; answered by ``{"state": …}`` lines or
``{"error": type, "message", "t"}``.

``log``: a transport connected (rcl's logging set up as the platform sets it), then an info
and a warning through an rclpy logger; ``{"logged": true}``, and it ends at the end of stdin.

``session OVERRIDES…``: a Session (``platform=ros2`` with ``mq3_ros``/``windsonic_ros`` and the
given overrides) inside the platform's ``with``; READY once both sensors' subscriptions see a
publisher; stdin ``wait COUNTS SPEED`` waits until the sensors read those, then prints the
readings (step 1), the clock and the sensors' latest header stamps.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from typing import Any

import numpy as np

from oslkit.interfaces import BuildContext
from oslkit_plugins.turtlebot3.ros import (ClockStalledError, Ros2Settings, Ros2Transport,
                                           RosPlatform, RosPlatformConfig)

_print_lock = threading.Lock()


def say(obj: Any) -> None:
    with _print_lock:
        print(obj if isinstance(obj, str) else json.dumps(obj), flush=True)


def to_dict(msg: Any) -> Any:
    """A ROS 2 message as nested plain values."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, bytes):
        return msg[0] if len(msg) == 1 else list(msg)
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [to_dict(m) for m in msg]
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    return msg


def fill(msg: Any, fields: dict) -> Any:
    """Set ``fields`` (nested) on ``msg``, converted to the types the message has."""
    for name, value in fields.items():
        current = getattr(msg, name)
        if isinstance(value, dict):
            fill(current, value)
        elif isinstance(current, float):
            setattr(msg, name, float(value))
        elif isinstance(current, int) and not isinstance(current, bool):
            setattr(msg, name, int(value))
        else:
            setattr(msg, name, value)
    return msg


def transport(name: str, **settings: Any) -> Ros2Transport:
    t = Ros2Transport(Ros2Settings(node_name=name, **settings), by=f"the {name} test node")
    t.connect()
    return t


def context(dt_s: float, **components: Any) -> BuildContext:
    return BuildContext(slot="platform", rng=np.random.default_rng(0), dt_s=dt_s,
                        components=components)


# ---------------------------------------------------------------------------- modes
def log_lines() -> None:
    """rcl's console (this process's stderr) after the transport set its logging up."""
    import rclpy.logging

    t = transport("log_node")
    logger = rclpy.logging.get_logger("oslkit_log_test")
    logger.info("rcl info: chatter")
    logger.warning("rcl warning: worth seeing")
    say("READY")
    say({"logged": True})
    try:
        sys.stdin.read()
    finally:
        t.shutdown()


def echo() -> None:
    t = transport("echo_node")
    Odometry = t.message("nav_msgs/Odometry")
    odom = t.publisher("/odom", Odometry)

    def on_twist(twist: Any) -> None:
        msg = Odometry()
        msg.header.stamp = t.stamp()
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_footprint"
        msg.twist.twist = twist
        msg.pose.pose.orientation.w = 1.0
        odom.publish(msg)

    t.subscribe("/cmd_vel", "geometry_msgs/Twist", on_twist)
    say("READY")
    try:
        sys.stdin.read()
    finally:
        t.shutdown()


def probe(spec: dict) -> None:
    t = transport("probe_node")
    subs = {topic: t.subscribe(topic, kind, lambda m, topic=topic: say(
        {"topic": topic, "msg": to_dict(m), "t": time.monotonic()}))
        for topic, kind in spec.get("subscribe", [])}
    pubs = {topic: (t.publisher(topic, kind), t.message(kind))
            for topic, kind in spec.get("publish", [])}
    say("READY")
    try:
        for line in sys.stdin:
            words = line.split(maxsplit=2)
            if words[:1] == ["pub"]:
                pub, cls = pubs[words[1]]
                pub.publish(fill(cls(), json.loads(words[2]) if len(words) > 2 else {}))
                say({"sent": words[1], "t": time.monotonic()})
            elif words[:1] == ["count"]:
                say({"publishers": {k: s.publisher_count() for k, s in subs.items()},
                     "subscribers": {k: p.subscriber_count() for k, (p, _) in pubs.items()}})
    finally:
        t.shutdown()


def clock(dt_s: float, steps: int, clock_timeout_s: float) -> None:
    config = RosPlatformConfig(version=2, node_name="clock_node", use_sim_time=True,
                               clock_timeout_s=clock_timeout_s)
    platform = RosPlatform(config, context(dt_s))
    with platform:
        say("READY")
        sys.stdin.readline()  # "start": the test's /clock publisher is matched
        try:
            for step in range(steps):
                platform.wait_for_step(step)
                say({"step": step, "time_s": platform.time_s(step),
                     "now_s": platform.transport.now_s()})
        except ClockStalledError as exc:
            say({"stalled": str(exc)})


def wall() -> None:
    platform = RosPlatform(RosPlatformConfig(version=2, node_name="wall_node",
                                             use_sim_time=False), context(0.1))
    out: dict = {}
    with platform:
        say("READY")
        out["transport"] = type(platform.transport).__name__
        platform.wait_for_step(0)
        t0 = time.monotonic()
        for step in (1, 2):
            platform.wait_for_step(step)
        out["two_steps_s"] = time.monotonic() - t0
        out["time_s_2"] = platform.time_s(2)
        out["overruns_before"] = platform.overruns
        t2 = time.monotonic()
        time.sleep(0.35)  # a slow decision: step 3 is late
        late = time.monotonic()
        out["time_s_3_expected"] = out["time_s_2"] + late - t2
        platform.wait_for_step(3)
        out["late_wait_s"] = time.monotonic() - late
        out["overruns"], out["episode_overruns"] = platform.overruns, platform.episode_overruns
        out["time_s_3"] = platform.time_s(3)
        platform.wait_for_step(4)
        out["time_s_4"] = platform.time_s(4)
        platform.wait_for_step(0)
        out["new_episode"] = [platform.time_s(0), platform.episode_overruns]
    out["connected_after"] = platform.transport.connected
    platform.disconnect()  # harmless twice
    say(out)


def contract() -> None:
    from oslkit import testing
    from oslkit.app import compose
    from oslkit.session import Session

    session = Session(compose(["output.progress=false", "platform=ros2",
                               "platform.localhost_only=true"]))
    out: dict = {}
    say("READY")
    try:
        platform = session.build("platform")
        out["platform"] = [type(platform).__name__, platform.version,
                           type(platform.transport).__name__]
        testing.check_platform(platform)
        out["contract"] = "ok"
        t = platform.transport
        out["msg_spelling"] = t.message("geometry_msgs/msg/Twist") is t.message("geometry_msgs/Twist")
        for bad in ("no_such_msgs/Thing", "Twist"):
            try:
                t.message(bad)
            except Exception as exc:  # one sentence each
                out[bad] = str(exc)
        out["stamp_s"] = t.seconds(t.stamp_at(12.5))
    finally:
        session.close()
    say(out)


def actuator(ns: str, settings: dict) -> None:
    from oslkit.types import Command
    from oslkit_plugins.turtlebot3.ros_actuator import Turtlebot3Actuator, Turtlebot3Config
    from oslkit_plugins.world import MapConfig, MapWorld

    dt_s = float(settings.pop("dt_s", 0.5))
    platform = RosPlatform(RosPlatformConfig(version=2, node_name="oslkit_test",
                                             use_sim_time=False), context(dt_s))
    platform.connect()
    world = MapWorld(MapConfig(x_max=820, y_min=-165, y_max=165, source_x=60, source_y=0),
                     context(dt_s))
    ctx = BuildContext(slot="actuator", rng=np.random.default_rng(0), dt_s=dt_s,
                       components={"world": world, "platform": platform})
    act = Turtlebot3Actuator(Turtlebot3Config(robots=[ns], **settings), ctx)

    def state(s: Any) -> dict:
        return {"state": {"position": np.asarray(s.position).tolist(),
                          "heading": np.asarray(s.heading_rad).tolist()}, "t": time.monotonic()}

    say("READY")
    try:
        for line in sys.stdin:
            words = line.split()
            try:
                if words[0] == "reset":
                    x, y, h = map(float, words[1:4])
                    say(state(act.reset(np.array([[x, y]]), np.array([h]))))
                elif words[0] == "apply":  # one state line per step
                    heading, speed = float(words[1]), float(words[2])
                    cmd = Command(np.array([heading]), np.array([speed]))
                    for _ in range(int(words[3]) if len(words) > 3 else 1):
                        say(state(act.apply(cmd, np.array([0]))))
                elif words[0] == "stop":
                    act.stop_robots()
                    say(state(act.state))
                elif words[0] == "close":
                    act.close()
                    say({"closed": True, "t": time.monotonic()})
            except Exception as exc:
                say({"error": type(exc).__name__, "message": str(exc), "t": time.monotonic()})
    finally:
        act.close()
        platform.disconnect()


def session(overrides: list[str]) -> None:
    from oslkit.app import compose
    from oslkit.session import Session
    from oslkit.types import RobotState

    s = Session(compose(["output.progress=false", "platform=ros2",
                         "platform.use_sim_time=false", "platform.node_name=oslkit_test",
                         "world=map", "plume_source=none", "sensor@sensors.chemical=mq3_ros",
                         "sensor@sensors.anemometer=windsonic_ros", *overrides]))
    try:
        pipeline = s.pipeline
        gas, wind = pipeline.sensors["chemical"], pipeline.sensors["anemometer"]
        state = RobotState(np.array([[400.0, 0.0]]), np.array([0.0]))
        ids = np.arange(1)
        with pipeline.platform:
            for sensor in (gas, wind):
                sensor.reset(1)
            before = gas.read(state, 0, ids)
            deadline = time.monotonic() + 30
            while not (gas._subscription.publisher_count() >= 1
                       and wind._subscription.publisher_count() >= 1):
                if time.monotonic() > deadline:
                    raise SystemExit("the sensors' subscriptions saw no publisher")
                time.sleep(0.02)
            say({"types": [type(gas).__name__, type(wind).__name__],
                 "platform": type(pipeline.platform.transport).__name__,
                 "before": {"concentration": before["concentration"][0],
                            "gas_age_s": before["gas_age_s"][0]}})
            say("READY")
            for line in sys.stdin:
                words = line.split()
                if words[:1] != ["wait"]:
                    continue
                counts, speed = float(words[1]), float(words[2])
                deadline = time.monotonic() + 30
                while not (gas.read(state, 0, ids)["gas_adc_counts"][0] == counts and math.isclose(
                        wind.read(state, 0, ids)["wind_speed_sensor_mps"][0], speed,
                        abs_tol=1e-6)):
                    if time.monotonic() > deadline:
                        say({"error": "timed out waiting for the readings"})
                        break
                    time.sleep(0.02)
                g, w = gas.read(state, 1, ids), wind.read(state, 1, ids)
                now = pipeline.platform.now_s()
                say({"gas": {k: float(v[0]) for k, v in g.items()},
                     "wind": {k: float(v[0]) for k, v in w.items()},
                     "now_s": now, "gas_stamp_s": gas._fetch()[1]})
    finally:
        s.close()


if __name__ == "__main__":
    # SIGTERM from the fixture's teardown: leave through the finally blocks (the node destroyed,
    # the context shut down), so no DDS participant is left behind
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    mode, args = sys.argv[1], sys.argv[2:]
    if mode == "echo":
        echo()
    elif mode == "probe":
        probe(json.loads(args[0]))
    elif mode == "clock":
        clock(float(args[0]), int(args[1]), float(args[2]))
    elif mode == "wall":
        wall()
    elif mode == "contract":
        contract()
    elif mode == "actuator":
        actuator(args[0], json.loads(args[1]))
    elif mode == "session":
        session(args)
    elif mode == "log":
        log_lines()
    else:
        raise SystemExit(f"unknown mode {mode!r}")
