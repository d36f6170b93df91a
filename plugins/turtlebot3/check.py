"""``hardware check``: the pre-flight check on the PC before a session on the robot.

``python -m oslkit hardware check [--seconds 3] [--master-uri URI] [--mq3-port P]
[--windsonic-port P] [--calibration FILE] [--json]`` looks at everything a run with
``platform=ros1 sensor@sensors.chemical=mq3_ros sensor@sensors.anemometer=windsonic_ros
actuator=turtlebot3`` needs, and prints one line per item: what, its status (``ok``, ``WARN``,
``FAIL``, or ``-`` for not checked), what was measured, and what to do.

* the ROS connection: the master answers (at ``--master-uri``, else ``ROS_MASTER_URI``; the line
  names which), this PC's ``ROS_IP`` (set, an address of this PC, reachable from the master's
  side);
* each topic, measured for ``--seconds``: its rate and the age of its latest message (from the
  header stamp, else from its arrival): ``/odom`` (the base's pose, ≥ 10 Hz), ``/oslkit/gas`` and
  ``/oslkit/wind`` (the robot-side node), ``/diagnostics`` (the node's per-device status),
  ``/cmd_vel`` has a subscriber (the base), and ``/clock`` when ``use_sim_time`` is on; the
  topic names default to the sensors' and the actuator's own defaults;
* the clock: ``use_sim_time``, and the offset between the robot's header stamps and this PC's
  clock (keep it small, e.g. with chrony: the readings' ages are measured across it);
* bench mode: the serial devices given (``--mq3-port``, ``--windsonic-port``): the port exists,
  opens, and sends valid frames (the same parsers as the sensors; valid and dropped counts);
* the MQ-3 calibration file (``--calibration``): present, valid, its baseline, gain and age.

Exit status: 0 when no item FAILs (WARNs are reported, not fatal), 1 when a required item is
missing or failing — **an unreachable master is a finding, exit 1**, with the URI and where it
came from in its line — and 2 for a bad command line, or ROS not installed while ROS items were
asked for (one sentence naming the install command; ``--no-ros`` checks the serial devices and
the calibration without ROS).

ROS items go through the :class:`~.ros.transport.Transport` interface (``--ros 2`` takes
``Ros2Transport`` from :mod:`.ros.ros2` where it exists); only the master, ``ROS_IP`` and the
names of the nodes on a topic are ROS 1's own (its master's XML-RPC API).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import math
import os
import socket
import statistics
import threading
import time
import xmlrpc.client
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Optional, TextIO
from urllib.parse import urlparse

from oslkit.errors import ConfigError, OslkitError

from .calibration import read_calibration
from .protocols import MQ3Parser, WindSonicParser
from .protocols.mq3 import STATUS_TEXT as MQ3_STATUS_TEXT
from .readings import MQ3ReadingConfig
from .ros_actuator import POSE_TYPES, Turtlebot3Config
from .ros_sensors import MESSAGE_TYPE as SENSOR_MESSAGE_TYPE, MQ3RosConfig, WindSonicRosConfig
from .sampling import collect
from .serial_link import DeviceError, open_serial

__all__ = ["FAIL", "Item", "OK", "SKIP", "WARN", "add_arguments", "exit_status", "run",
           "run_checks"]

BY = "hardware check"
OK, WARN, FAIL, SKIP = "ok", "WARN", "FAIL", "-"

_ACTUATOR = Turtlebot3Config()
_GAS, _WIND = MQ3RosConfig(), WindSonicRosConfig()
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTIC_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
#: what starts the base and the robot-side node, by ROS version
BRINGUPS = {"1": "start the robot's bringup (roslaunch turtlebot3_bringup turtlebot3_robot.launch)",
            "2": "start the robot's bringup (ros2 launch turtlebot3_bringup robot.launch.py)"}
NODES = {"1": "start the robot-side node (roslaunch oslkit_hardware oslkit_sensors.launch; "
              "hardware/README.md)",
         "2": "start the robot-side node (hardware/README.md)"}
BRINGUP = BRINGUPS["1"]
CHRONY = "sync the clocks, e.g. chrony on the PC and the robot"


@dataclass
class Item:
    """One line of the report.

    Attributes:
        what: what was checked ("/odom (nav_msgs/Odometry)").
        status: ``ok``, ``WARN``, ``FAIL`` or ``-`` (not checked).
        value: what was measured, in words.
        advice: what to do (empty when nothing).
        required: whether a run needs it (only required items FAIL).
        data: the numbers behind ``value`` (for ``--json``).
    """

    what: str
    status: str
    value: str
    advice: str = ""
    required: bool = True
    data: dict = field(default_factory=dict)


def exit_status(items: list[Item]) -> int:
    """0 when no item failed, else 1."""
    return 1 if any(i.status == FAIL for i in items) else 0


# ---------------------------------------------------------------------------- command line
def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be > 0; got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.usage = ("python -m oslkit hardware check [--no-ros] [--ros 1|2] [--master-uri URI] "
                    "[--seconds S] [--mq3-port P] [--windsonic-port P] [--calibration FILE] "
                    "[--json] [more: --help]")
    ros = parser.add_argument_group("ROS (skipped with --no-ros)")
    ros.add_argument("--no-ros", action="store_true",
                     help="check only the serial devices and the calibration (no ROS needed)")
    ros.add_argument("--ros", choices=("1", "2"), default="1", help="ROS 1 (default) or ROS 2")
    ros.add_argument("--master-uri", default=None,
                     help="the ROS 1 master (default: ROS_MASTER_URI, else http://localhost:11311)")
    ros.add_argument("--ros-ip", default=None, help="this PC's address (default: ROS_IP)")
    ros.add_argument("--connect-timeout-s", type=_positive, default=3.0,
                     help="how long to wait for the master (default 3 s)")
    ros.add_argument("--odom-topic", default=_ACTUATOR.pose_topic,
                     help=f"the base's pose (default {_ACTUATOR.pose_topic})")
    ros.add_argument("--pose-type", default=_ACTUATOR.pose_type, choices=POSE_TYPES,
                     help=f"its type (default {_ACTUATOR.pose_type})")
    ros.add_argument("--min-odom-hz", type=_positive, default=10.0,
                     help="the pose's expected rate (default 10 Hz; the bringup sends 30)")
    ros.add_argument("--gas-topic", default=_GAS.topic, help=f"default {_GAS.topic}")
    ros.add_argument("--min-gas-hz", type=_positive, default=5.0,
                     help="default 5 Hz (the MQ-3 reader sends 10)")
    ros.add_argument("--wind-topic", default=_WIND.topic, help=f"default {_WIND.topic}")
    ros.add_argument("--min-wind-hz", type=_positive, default=0.5,
                     help="default 0.5 Hz (the WindSonic's default output is 1 Hz)")
    ros.add_argument("--diagnostics-topic", default=DIAGNOSTICS_TOPIC,
                     help=f"the node's device status (default {DIAGNOSTICS_TOPIC})")
    ros.add_argument("--cmd-vel-topic", default=_ACTUATOR.cmd_vel_topic,
                     help=f"the base's velocity command (default {_ACTUATOR.cmd_vel_topic})")
    ros.add_argument("--max-clock-offset-s", type=_positive, default=0.1,
                     help="warn when the robot's stamps and this PC's clock differ by more "
                          "(default 0.1 s)")
    serial = parser.add_argument_group("serial devices on this PC (bench mode)")
    serial.add_argument("--mq3-port", default=None, help="the MQ-3 reader's port (not checked "
                                                         "when not given)")
    serial.add_argument("--mq3-baud", type=int, default=115200)
    serial.add_argument("--windsonic-port", default=None, help="the WindSonic's port")
    serial.add_argument("--windsonic-baud", type=int, default=9600)
    parser.add_argument("--calibration", type=Path, default=MQ3ReadingConfig.calibration,
                        help="the MQ-3 calibration file (sensors.chemical.calibration; default: "
                             "none, as the sensors' default)")
    parser.add_argument("--max-calibration-age-days", type=_positive, default=30.0,
                        help="warn when the calibration is older (default 30 days)")
    parser.add_argument("--seconds", type=_positive, default=3.0,
                        help="how long to measure topics and serial ports (default 3 s)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")


def run(args: argparse.Namespace, out: TextIO) -> int:
    items = run_checks(args)
    status = exit_status(items)
    if args.json:
        json.dump({"ok": status == 0, "exit_status": status,
                   "items": [asdict(i) for i in items]}, out, indent=2)
        out.write("\n")
    else:
        out.write(format_table(items, args))
    return status


def format_table(items: list[Item], args: argparse.Namespace | None = None) -> str:
    rows = [("what", "status", "value", "what to do")]
    rows += [(i.what, i.status, i.value, i.advice) for i in items]
    widths = [max(len(r[k]) for r in rows) for k in range(3)]
    lines = []
    if args is not None:
        lines.append(f"oslkit hardware check ({args.seconds:g} s per measurement)")
    for n, row in enumerate(rows):
        lines.append(("  ".join(c.ljust(w) for c, w in zip(row[:3], widths)) + "  "
                      + row[3]).rstrip())
        if n == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 10)
    failed = [i.what for i in items if i.status == FAIL]
    warned = [i.what for i in items if i.status == WARN]
    if failed:
        lines.append(f"FAIL: {len(failed)} required item(s) failed: {'; '.join(failed)}")
    else:
        lines.append("ok: every required item passed"
                     + (f" ({len(warned)} warning(s))" if warned else ""))
    return "\n".join(lines) + "\n"


def run_checks(args: argparse.Namespace) -> list[Item]:
    """Every item asked for, in report order; serial ports are read while topics are measured."""
    loaded: Any = None
    if not args.no_ros:
        loaded = _load_ros(args)  # before anything: no ROS is one sentence (exit 2)
    serial_jobs = [_SerialJob(name, port, baud, parser, min_hz, args.seconds)
                   for name, port, baud, parser, min_hz in (
                       ("MQ-3", args.mq3_port, args.mq3_baud, MQ3Parser, 5.0),
                       ("WindSonic", args.windsonic_port, args.windsonic_baud, WindSonicParser,
                        0.5)) if port]
    for job in serial_jobs:
        job.start()
    items: list[Item] = []
    try:
        if not args.no_ros:
            items += _ros_checks(args, loaded)
    finally:
        for job in serial_jobs:
            job.join()
    items += [job.item for job in serial_jobs]
    items.append(calibration_item(args.calibration, args.max_calibration_age_days))
    return items


# ---------------------------------------------------------------------------- ROS
def _load_ros(args: argparse.Namespace) -> Any:
    """ROS 1: rospy (MissingDependencyError naming the apt command where it is missing);
    ROS 2: the Ros2Transport class."""
    from .ros import loader

    by = f"{BY} (its ROS items; --no-ros skips them)"
    if args.ros == "1":
        return loader.load_rospy(by)
    try:
        module = importlib.import_module(".ros.ros2", __package__)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.endswith("ros.ros2"):
            raise ConfigError(f"{BY} --ros 2: this oslkit has no ROS 2 transport "
                              f"(plugins/turtlebot3/ros/ros2.py); use --ros 1") from None
        raise
    if hasattr(loader, "load_rclpy"):
        loader.load_rclpy(by)  # no ROS 2: one sentence naming the install command
    return module


def _make_transport(args: argparse.Namespace, module: Any) -> Any:
    if args.ros == "1":
        from .ros import Ros1Settings, Ros1Transport

        return Ros1Transport(Ros1Settings(master_uri=args.master_uri, ros_ip=args.ros_ip,
                                          node_name="oslkit_check", anonymous=True,
                                          connect_timeout_s=args.connect_timeout_s), by=BY)
    cls = module.Ros2Transport
    settings_cls = getattr(module, "Ros2Settings", None)
    if settings_cls is None:
        return cls(by=BY)
    known = {f.name for f in fields(settings_cls)}
    wanted = {"node_name": "oslkit_check", "anonymous": True,
              "connect_timeout_s": args.connect_timeout_s}
    return cls(settings_cls(**{k: v for k, v in wanted.items() if k in known}), by=BY)


def _stamp_s(msg: Any) -> Optional[float]:
    """A message's header stamp in seconds (ROS 1 ``to_sec()``, ROS 2 ``sec``/``nanosec``);
    None without a header or with a zero stamp."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return None
    if hasattr(stamp, "to_sec"):
        value = float(stamp.to_sec())
    elif hasattr(stamp, "nanosec"):
        value = stamp.sec + stamp.nanosec * 1e-9
    else:
        value = stamp.secs + stamp.nsecs * 1e-9
    return value if value > 0 else None


@dataclass
class TopicSpec:
    """A topic to measure and how to judge it."""

    topic: str
    msg_type: str
    required: bool
    min_hz: float = 0.0
    max_age_s: float = math.inf
    advice: str = ""


class TopicProbe:
    """Every message's arrival (PC's ROS clock) and header stamp on one topic."""

    def __init__(self, transport: Any, spec: TopicSpec) -> None:
        self.spec, self.transport = spec, transport
        self.arrivals: list[float] = []
        self.stamps: list[Optional[float]] = []
        self.latest: Any = None
        self.error = ""
        self._lock = threading.Lock()
        try:
            self.subscription = transport.subscribe(spec.topic, spec.msg_type, self._on_message)
        except OslkitError as exc:  # a message package that is not installed
            self.subscription, self.error = None, str(exc)

    def _on_message(self, msg: Any) -> None:
        now = self.transport.now_s()
        with self._lock:
            self.arrivals.append(now)
            self.stamps.append(_stamp_s(msg))
            self.latest = msg

    def snapshot(self) -> tuple[list[float], list[Optional[float]], Any]:
        with self._lock:
            return list(self.arrivals), list(self.stamps), self.latest

    def publishers(self) -> int:
        return self.subscription.publisher_count() if self.subscription is not None else 0

    def close(self) -> None:
        if self.subscription is not None:
            self.subscription.close()


def _names(nodes: Optional[list[str]]) -> str:
    return f" ({', '.join(nodes)})" if nodes else ""


def topic_item(probe: TopicProbe, now_s: float, seconds: float,
               nodes: Optional[list[str]] = None) -> Item:
    """The line of one topic: rate and latest age, judged against its spec."""
    spec = probe.spec
    what = f"{spec.topic} ({spec.msg_type})"
    fail = FAIL if spec.required else WARN
    if probe.error:
        return Item(what, fail, "cannot subscribe", probe.error, spec.required)
    arrivals, stamps, _ = probe.snapshot()
    n = len(arrivals)
    data: dict[str, Any] = {"messages": n, "publishers": probe.publishers(),
                            "publisher_nodes": nodes or []}
    if n == 0:
        if data["publishers"] or nodes:
            value = f"published{_names(nodes)} but no message in {seconds:g} s"
            advice = (f"the publisher is connected but silent: check the device and "
                      f"{DIAGNOSTICS_TOPIC}; {spec.advice}" if spec.topic != DIAGNOSTICS_TOPIC
                      else spec.advice)
            if not data["publishers"]:
                value = f"listed{_names(nodes)} but not connected: no message in {seconds:g} s"
                advice = ("the publisher's node cannot be reached: set ROS_IP on both ends "
                          "to addresses the other side reaches (docs/ros.md), or it died "
                          "without unregistering (rosnode cleanup)")
        else:
            value, advice = "no publisher", spec.advice
        return Item(what, fail, value, advice, spec.required, data)
    rate = (n - 1) / (arrivals[-1] - arrivals[0]) if n > 1 and arrivals[-1] > arrivals[0] else None
    stamp = stamps[-1]
    age = now_s - (stamp if stamp is not None else arrivals[-1])
    data.update(rate_hz=rate, latest_age_s=age, age_from="header stamp" if stamp is not None
                else "arrival")
    rate_text = f"{rate:.1f} Hz" if rate is not None else f"1 message in {seconds:g} s"
    value = f"{rate_text}, latest {age:.2f} s old" + _names(nodes)
    status, advice = OK, ""
    if (rate if rate is not None else 1.0 / seconds) < spec.min_hz:
        status, advice = WARN, f"expected ≥ {spec.min_hz:g} Hz; {spec.advice}"
    if age > spec.max_age_s:
        status = WARN
        advice = (f"the latest message is older than {spec.max_age_s:g} s (what the run "
                  f"tolerates): did it stop, or are the clocks apart? " + advice).strip()
    return Item(what, status, value, advice, spec.required, data)


def _ros1_graph(uri: str, timeout_s: float) -> tuple[dict, dict] | None:
    """The ROS 1 master's (publishers, subscribers): topic → node names; None on failure."""
    class _Timeout(xmlrpc.client.Transport):
        def make_connection(self, host: Any) -> Any:
            conn = super().make_connection(host)
            conn.timeout = timeout_s
            return conn

    try:
        proxy = xmlrpc.client.ServerProxy(uri, transport=_Timeout())
        code, _, (pubs, subs, _) = proxy.getSystemState("/oslkit_check")
    except (OSError, xmlrpc.client.Error, ValueError):
        return None
    if code != 1:
        return None
    return dict(pubs), dict(subs)


def _local_address_towards(host: str, port: int) -> Optional[str]:
    """The address this PC's packets to ``host`` leave from (a UDP connect sends nothing)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.connect((host, port or 11311))
            return str(sock.getsockname()[0])
    except OSError:
        return None


def _is_local_address(ip: str) -> bool:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind((ip, 0))
        return True
    except OSError:
        return False


def _is_loopback(host: str) -> bool:
    try:
        return socket.gethostbyname(host).startswith("127.")
    except OSError:
        return False


def ros_ip_item(ros_ip: Optional[str], master_uri: str) -> Item:
    """This PC's ROS_IP against the master's address: the address the robot connects back to."""
    parsed = urlparse(master_uri)
    host, port = parsed.hostname or "localhost", parsed.port or 11311
    local_master = _is_loopback(host)
    route = None if local_master else _local_address_towards(host, port)
    hostname = os.environ.get("ROS_HOSTNAME")
    what = "ROS_IP (this PC's address)"
    suggest = f"ROS_IP={route}" if route else "ROS_IP=<this PC's LAN address>"
    data = {"ros_ip": ros_ip, "ros_hostname": hostname, "route_address": route,
            "master_host": host}
    if not ros_ip:
        if hostname:
            return Item(what, OK, f"not set; ROS_HOSTNAME={hostname}", "", True, data)
        if local_master:
            return Item(what, OK, "not set (the master is on this PC)", "", True, data)
        return Item(what, WARN, f"not set: this PC advertises its host name "
                                f"{socket.gethostname()!r}", f"set {suggest} unless the robot "
                                f"resolves that name (docs/ros.md)", True, data)
    if not _is_local_address(ros_ip):
        return Item(what, FAIL, f"{ros_ip} is not an address of this PC",
                    f"set {suggest}", True, data)
    if not local_master and ros_ip.startswith("127."):
        return Item(what, FAIL, f"{ros_ip}: the robot ({host}) cannot connect back to loopback",
                    f"set {suggest}", True, data)
    if route and route != ros_ip:
        return Item(what, WARN, f"{ros_ip}, but the route to the master ({host}) leaves from "
                                f"{route}", f"check that the robot reaches {ros_ip}, or set "
                                f"{suggest}", True, data)
    return Item(what, OK, ros_ip, "", True, data)


def _ros_checks(args: argparse.Namespace, loaded: Any) -> list[Item]:
    items: list[Item] = []
    bringup, node = BRINGUPS[args.ros], NODES[args.ros]
    specs = [
        TopicSpec(args.odom_topic, args.pose_type, True, args.min_odom_hz,
                  _ACTUATOR.odom_max_age_s, bringup),
        TopicSpec(args.gas_topic, SENSOR_MESSAGE_TYPE, True, args.min_gas_hz, _GAS.max_age_s,
                  node + "; the MQ-3 reader's cable"),
        TopicSpec(args.wind_topic, SENSOR_MESSAGE_TYPE, True, args.min_wind_hz,
                  _WIND.max_age_s, node + "; the WindSonic's cable and power"),
    ]
    diag_spec = TopicSpec(args.diagnostics_topic, "diagnostic_msgs/DiagnosticArray", False,
                          advice="the robot-side node publishes it: " + node)
    uri = ""
    if args.ros == "1":
        from .ros.ros1 import master_online, resolve_master_uri

        uri, source = resolve_master_uri(args.master_uri)
        if args.master_uri:
            source = "from --master-uri"
        deadline = time.monotonic() + args.connect_timeout_s
        while not (online := master_online(uri, timeout_s=min(1.0, args.connect_timeout_s))):
            if time.monotonic() >= deadline:
                break
            time.sleep(0.2)
        what = "ROS master"
        if not online:
            items.append(Item(what, FAIL, f"no answer at {uri} ({source}) within "
                                          f"{args.connect_timeout_s:g} s",
                              "start one (roscore; on the Turtlebot3 the bringup does) or set "
                              "ROS_MASTER_URI=http://<robot>:11311 (or --master-uri)",
                              True, {"uri": uri, "source": source}))
            for spec in [*specs, diag_spec]:
                items.append(Item(f"{spec.topic} ({spec.msg_type})", SKIP,
                                  "not checked: no ROS master", "", spec.required))
            return items
        items.append(Item(what, OK, f"answers at {uri} ({source})", "", True,
                          {"uri": uri, "source": source}))
        items.append(ros_ip_item(args.ros_ip or os.environ.get("ROS_IP"), uri))
    else:
        domain = os.environ.get("ROS_DOMAIN_ID", "")
        items.append(Item("ROS_DOMAIN_ID", OK, domain or "not set (0)", "", False,
                          {"ros_domain_id": domain}))
    transport = _make_transport(args, loaded)
    transport.connect()
    probes: list[TopicProbe] = []
    try:
        sim = bool(transport.uses_sim_time)
        items.append(Item("use_sim_time", OK, "on: the ROS clock is /clock" if sim else
                          "off: the ROS clock is wall time", "", True, {"use_sim_time": sim}))
        if sim:
            specs.append(TopicSpec("/clock", "rosgraph_msgs/Clock", True, 1.0, math.inf,
                                   "use_sim_time is on: start what publishes /clock (the "
                                   "simulation, rosbag play --clock) or turn it off"))
        probes = [TopicProbe(transport, s) for s in [*specs, diag_spec]]
        cmd_pub = transport.publisher(args.cmd_vel_topic, "geometry_msgs/Twist", queue_size=1)
        time.sleep(args.seconds)  # measuring: the probes count in the transport's threads
        now = transport.now_s()
        graph = _ros1_graph(uri, args.connect_timeout_s) if uri else None
        pubs, subs = graph if graph is not None else ({}, {})
        me = transport.node_name if hasattr(transport, "node_name") else ""
        for probe in probes[:-1]:
            nodes = [n for n in pubs.get(probe.spec.topic, []) if n != me] or None
            items.append(topic_item(probe, now, args.seconds, nodes))
        items.append(clock_offset_item(probes[:-1], args.max_clock_offset_s))
        items += diagnostics_items(probes[-1], now, args.seconds)
        items.append(cmd_vel_item(args.cmd_vel_topic, cmd_pub.subscriber_count(),
                                  [n for n in subs.get(args.cmd_vel_topic, []) if n != me]
                                  if graph is not None else None, bringup))
    finally:
        for probe in probes:
            probe.close()
        transport.shutdown()
    return items


def clock_offset_item(probes: list[TopicProbe], max_offset_s: float) -> Item:
    """This PC's ROS clock minus the robot's header stamps: the smallest (arrival − stamp) of
    each topic (the network's delay at its least), the median over the topics."""
    what = "clock offset (PC − robot stamps)"
    per_topic = {}
    for probe in probes:
        arrivals, stamps, _ = probe.snapshot()
        diffs = [a - s for a, s in zip(arrivals, stamps) if s is not None]
        if diffs and probe.spec.topic != "/clock":
            per_topic[probe.spec.topic] = min(diffs)
    if not per_topic:
        return Item(what, SKIP, "not measured: no stamped message", "", True)
    offset = statistics.median(per_topic.values())
    data = {"offset_s": offset, "per_topic_s": per_topic}
    value = f"{offset * 1000:+.1f} ms (from {', '.join(per_topic)})"
    stale_at = min(_GAS.max_age_s, _WIND.max_age_s, _ACTUATOR.odom_max_age_s)
    if abs(offset) > stale_at:
        return Item(what, FAIL, value, f"{CHRONY}: beyond {stale_at:g} s every reading counts "
                                       f"as stale (its age is measured from the stamp)",
                    True, data)
    if abs(offset) > max_offset_s:
        return Item(what, WARN, value, f"{CHRONY} (above {max_offset_s:g} s the readings' "
                                       f"ages are off by as much)", True, data)
    return Item(what, OK, value, "", True, data)


def _level(status: Any) -> int:
    level = status.level
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


def diagnostics_items(probe: TopicProbe, now_s: float, seconds: float) -> list[Item]:
    """One line per status of the latest ``DiagnosticArray`` (the node's devices)."""
    arrivals, _, latest = probe.snapshot()
    if latest is None:
        item = topic_item(probe, now_s, seconds)
        return [item]
    items = []
    for status in latest.status:
        values = {kv.key: kv.value for kv in status.values}
        level = _level(status)
        words = DIAGNOSTIC_LEVELS.get(level, str(level))
        value = f"{words}: {status.message}" if status.message != words else words
        if "frames" in values:
            dropped = sum(int(v) for k, v in values.items()
                          if k.startswith("dropped_") and v.isdigit())
            value += f"; {values['frames']} frames, {dropped} dropped"
            if values.get("last_frame_age_s"):
                value += f", last {float(values['last_frame_age_s']):.2f} s ago"
        advice = ""
        if level != 0:
            advice = (f"check the device on {status.hardware_id}: its cable, power and baud "
                      f"rate (hardware/README.md)" if status.hardware_id not in ("", "base")
                      else "see the robot-side node's log")
        items.append(Item(f"{probe.spec.topic}: {status.name}", OK if level == 0 else WARN,
                          value, advice, False, {"level": level, "message": status.message,
                                                 "hardware_id": status.hardware_id,
                                                 "values": values}))
    return items


def cmd_vel_item(topic: str, count: int, nodes: Optional[list[str]],
                 bringup: str = BRINGUP) -> Item:
    """Whether something (the base) subscribes the velocity command."""
    what = f"{topic} subscribers (the base)"
    data = {"subscribers": count, "subscriber_nodes": nodes or []}
    if nodes is not None:
        count = max(count, len(nodes))
    if count == 0:
        return Item(what, FAIL, "nobody subscribes", bringup, True, data)
    if nodes and all("oslkit_sensors" in n for n in nodes):
        return Item(what, WARN, f"only{_names(nodes)}: the sensor node's dead-man",
                    f"the base does not listen: {bringup}", True, data)
    return Item(what, OK, f"{count} subscriber(s){_names(nodes)}", "", True, data)


# ---------------------------------------------------------------------------- serial ports
class _SerialJob(threading.Thread):
    """Reads one serial device for ``seconds`` in a thread; :attr:`item` is its line."""

    def __init__(self, device: str, port: str, baud: int, parser_cls: Any, min_hz: float,
                 seconds: float) -> None:
        super().__init__(name=f"check-{device}", daemon=True)
        self.device, self.port, self.baud = device, port, baud
        self.parser_cls, self.min_hz, self.seconds = parser_cls, min_hz, seconds
        self.item = Item(f"{device} on {port}", SKIP, "not read")

    def run(self) -> None:
        try:
            self.item = serial_item(self.device, self.port, self.baud, self.parser_cls(),
                                    self.seconds, self.min_hz)
        except OslkitError as exc:  # pyserial not installed: one sentence in the line
            self.item = Item(f"{self.device} on {self.port}", FAIL, "not read", str(exc))


def serial_item(device: str, port: str, baud: int, parser: Any, seconds: float,
                min_hz: float, opener: Callable[..., Any] = open_serial) -> Item:
    """Whether ``port`` exists, opens and sends valid ``device`` frames within ``seconds``."""
    what = f"{device} on {port}"
    if "://" not in port and not Path(port).exists():
        return Item(what, FAIL, "the port does not exist",
                    "plug it in, or name the port it has (ls /dev/ttyUSB* /dev/ttyACM*; udev "
                    "names: hardware/README.md)", True, {"exists": False})
    try:
        ser = opener(port, baud, device=device, by=BY)
    except OslkitError as exc:
        return Item(what, FAIL, "cannot open it", str(exc), True, {"exists": True,
                                                                    "opens": False})
    try:
        t0 = time.monotonic()
        frames = collect(ser, parser, seconds, device, port)
        elapsed = time.monotonic() - t0
    except DeviceError as exc:
        return Item(what, FAIL, "failed while read", str(exc), True, {"exists": True,
                                                                       "opens": True})
    finally:
        ser.close()
    stats = parser.stats
    dropped = {k: v for k, v in stats.dropped.items() if v}
    data = {"exists": True, "opens": True, "baud": baud, "seconds": elapsed,
            "rate_hz": len(frames) / elapsed if elapsed > 0 else 0.0, **stats.as_dict()}
    drops = ", ".join(f"{k} {v}" for k, v in dropped.items()) or "none"
    value = f"{stats.frames} valid frames ({data['rate_hz']:.1f}/s), dropped: {drops}"
    if stats.gap_frames:
        value += f", {stats.gap_frames} missing in sequence"
    if stats.frames == 0:
        if dropped.get("status") and device == "MQ-3":
            advice = (f"the reader says {MQ3_STATUS_TEXT.get(stats.last_status, 'not OK')}: "
                      f"let the sensor preheat (120 s after power-on)")
        elif dropped:
            advice = (f"bytes arrive but no valid frame: check the baud rate ({baud}) and the "
                      f"device's output format (hardware/README.md)")
        else:
            advice = "nothing arrives: check the cable, the power and that this is the port"
        return Item(what, FAIL, value, advice, True, data)
    if data["rate_hz"] < min_hz or stats.total_dropped > stats.frames / 10:
        return Item(what, WARN, value, "expected ≥ %g frames/s with few drops: check the "
                                       "cable and the baud rate" % min_hz, True, data)
    return Item(what, OK, value, "", True, data)


# ---------------------------------------------------------------------------- calibration
def calibration_item(path: Optional[Path], max_age_days: float,
                     now: Optional[datetime.datetime] = None) -> Item:
    """The MQ-3 calibration file: present, valid, its baseline, gain and age."""
    what = "MQ-3 calibration"
    if path is None:
        default = MQ3ReadingConfig.baseline_counts
        hint = (" (./mq3_calibration.yaml exists: pass --calibration mq3_calibration.yaml)"
                if Path("mq3_calibration.yaml").is_file() else "")
        return Item(what, WARN, f"no file given: the sensors use baseline_counts "
                                f"({default:g}){hint}",
                    "calibrate each session: python -m oslkit hardware calibrate-mq3 --port … "
                    "--out FILE, then sensors.chemical.calibration=FILE and --calibration FILE",
                    False)
    what = f"MQ-3 calibration {path}"
    try:
        cal = read_calibration(path)
    except ConfigError as exc:
        return Item(what, FAIL, "missing" if not Path(path).expanduser().exists() else
                    "invalid", str(exc), True, {"path": str(path)})
    now = now or datetime.datetime.now(datetime.timezone.utc)
    written = None
    try:
        written = datetime.datetime.fromisoformat(str(cal.written)) if cal.written else None
    except ValueError:
        pass
    if written is not None and written.tzinfo is None:
        written = written.replace(tzinfo=datetime.timezone.utc)
    age_from = "written"
    if written is None:  # a hand-written file: its modification time
        written = datetime.datetime.fromtimestamp(Path(path).expanduser().stat().st_mtime,
                                                  datetime.timezone.utc)
        age_from = "file time"
    age_days = (now - written).total_seconds() / 86400
    gain = cal.gain_counts_per_ppm
    value = (f"baseline {cal.baseline_counts:.1f} counts, "
             + (f"gain {gain:.4g} counts/ppm" if gain else "no gain (ppm: NaN)")
             + f", {age_days:.1f} days old")
    data = {"path": str(path), "baseline_counts": cal.baseline_counts,
            "gain_counts_per_ppm": gain, "age_days": age_days, "age_from": age_from}
    if age_days > max_age_days:
        return Item(what, WARN, value, f"older than {max_age_days:g} days: recalibrate "
                                       f"(python -m oslkit hardware calibrate-mq3)", True, data)
    return Item(what, OK, value, "", True, data)
