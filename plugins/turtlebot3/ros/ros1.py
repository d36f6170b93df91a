"""The ROS 1 transport, over rospy (Debian bookworm's packages, or a ROS Noetic install).

rospy runs **one node per process** and reads the master's address from the environment, so
:class:`Ros1Transport` starts that node on first :meth:`~Ros1Transport.connect` and keeps it
until the process exits; :meth:`~Ros1Transport.shutdown` closes this transport's publishers and
subscriptions. A second transport in the same process shares the node, and asking it for another
master, or another clock, is a clean error. ``master_uri``/``ros_ip`` from config are handed to
rospy the only way it reads them, as ``ROS_MASTER_URI``/``ROS_IP`` in this process's environment.
"""

from __future__ import annotations

import logging
import os
import time
import xmlrpc.client
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Optional

from oslkit.errors import ConfigError

from .loader import load_message, load_rospy
from .logs import route_rospy_logs
from .transport import MasterUnreachableError, Publisher, Subscription, Transport

__all__ = ["DEFAULT_MASTER_URI", "Ros1Settings", "Ros1Transport", "master_online",
           "resolve_master_uri"]

log = logging.getLogger(__name__)

DEFAULT_MASTER_URI = "http://localhost:11311"
_CALLER = "/oslkit_probe"

#: (node name, master URI, sim time) of the node this process runs, once started
_node: tuple[str, str, bool] | None = None


@dataclass
class Ros1Settings:
    """How to reach the ROS 1 graph.

    Attributes:
        master_uri: the master's XML-RPC URI; None: ``ROS_MASTER_URI``, else
            ``http://localhost:11311``.
        ros_ip: the address other nodes reach this one at (``ROS_IP``); None: the environment's.
        node_name: this process's node name.
        anonymous: append a unique suffix to ``node_name`` (several oslkit runs on one master).
        use_sim_time: follow ``/clock``; None: what the master's ``/use_sim_time`` parameter
            says (ROS's convention); true/false: must agree with that parameter, and true sets
            it where it is unset.
        connect_timeout_s: how long to wait for the master to answer.
    """

    master_uri: Optional[str] = None
    ros_ip: Optional[str] = None
    node_name: str = "oslkit"
    anonymous: bool = False
    use_sim_time: Optional[bool] = None
    connect_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        if self.connect_timeout_s <= 0:
            raise ConfigError(f"connect_timeout_s must be > 0, got {self.connect_timeout_s}")
        if self.master_uri is not None and not self.master_uri.startswith(("http://",
                                                                             "https://")):
            raise ConfigError(f"master_uri must be an http:// URI such as "
                              f"http://192.168.0.10:11311, got {self.master_uri!r}")
        if not self.node_name or "/" in self.node_name.strip("/"):
            raise ConfigError(f"node_name must be a plain ROS name such as oslkit, got "
                              f"{self.node_name!r}")


def resolve_master_uri(configured: str | None) -> tuple[str, str]:
    """The master URI to use and where it came from (for messages)."""
    if configured:
        return configured, "from config"
    env = os.environ.get("ROS_MASTER_URI")
    if env:
        return env, "from ROS_MASTER_URI"
    return DEFAULT_MASTER_URI, "the default; ROS_MASTER_URI is not set"


@contextmanager
def _root_logging_kept() -> Iterator[None]:
    """Keep the root logger's handlers and level: rospy's ``init_node`` loads ROS's logging
    config with ``fileConfig``, which replaces them (the run's ``oslkit.log``, the console) and
    gives ``rosout`` a console handler of its own; rospy's loggers are then routed to the
    run's log, warnings to the console too (:func:`~.logs.route_rospy_logs`), not to ROS's
    log file."""
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    try:
        yield
    finally:
        for handler in root.handlers:
            if handler not in handlers:
                handler.close()
        root.handlers[:] = handlers
        root.setLevel(level)
        route_rospy_logs()


class _TimeoutTransport(xmlrpc.client.Transport):
    def __init__(self, timeout_s: float) -> None:
        super().__init__()
        self.timeout_s = timeout_s

    def make_connection(self, host: Any) -> Any:
        conn = super().make_connection(host)
        conn.timeout = self.timeout_s
        return conn


def _master(uri: str, timeout_s: float) -> xmlrpc.client.ServerProxy:
    return xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport(timeout_s))


def master_online(uri: str, timeout_s: float = 1.0) -> bool:
    """Whether a ROS master answers ``getPid`` at ``uri`` within ``timeout_s``."""
    try:
        code, _, _ = _master(uri, timeout_s).getPid(_CALLER)
        return code == 1
    except (OSError, xmlrpc.client.Error, ValueError):
        return False


def wait_for_master(uri: str, timeout_s: float, source: str) -> None:
    """Return once the master at ``uri`` answers; :class:`MasterUnreachableError` after
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not master_online(uri, timeout_s=min(1.0, timeout_s)):
        if time.monotonic() >= deadline:
            raise MasterUnreachableError(
                f"no ROS master answered at {uri} ({source}) within {timeout_s:g} s: start one "
                f"(roscore) or set ROS_MASTER_URI (or platform.master_uri) to the robot's master")
        time.sleep(0.2)


class _Publisher:
    def __init__(self, pub: Any) -> None:
        self._pub = pub

    def publish(self, msg: Any) -> None:
        self._pub.publish(msg)

    def subscriber_count(self) -> int:
        return int(self._pub.get_num_connections())

    def flush(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not self._written():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.002)
        return True

    def _written(self) -> bool:
        """Whether every connection has written what it was given. A publisher with a
        ``queue_size`` wraps each connection in rospy's QueuedConnection, whose own thread
        takes the whole queue under its lock and writes it outside the lock, then waits on its
        condition again; so "written" is: queue empty *and* that thread waiting (or the
        connection gone). Unregistering before that closes the socket under the write."""
        if self._pub is None:
            return True
        for conn in list(getattr(self._pub.impl, "connections", ()) or ()):
            lock = getattr(conn, "_lock", None)
            cond = getattr(conn, "_cond_data_available", None)
            if lock is None or cond is None:  # a plain connection: publish() wrote it
                continue
            with lock:
                if getattr(conn._connection, "done", True):
                    continue
                if conn._queue or not getattr(cond, "_waiters", True):
                    return False
        return True

    def close(self) -> None:
        if self._pub is not None:
            self._pub.unregister()
            self._pub = None


class _Subscription:
    def __init__(self, sub: Any) -> None:
        self._sub = sub

    def publisher_count(self) -> int:
        return int(self._sub.get_num_connections())

    def close(self) -> None:
        if self._sub is not None:
            self._sub.unregister()
            self._sub = None


class Ros1Transport(Transport):
    """:class:`~.transport.Transport` over rospy; ``by`` names what asked for it in errors."""

    ros_version = 1

    def __init__(self, settings: Ros1Settings | None = None, *, by: str = "platform=ros1") -> None:
        self.settings = settings or Ros1Settings()
        self.by = by
        self._rospy: Any = None
        self._open: list[_Publisher | _Subscription] = []
        self._sim = False

    # ------------------------------------------------------------------ connection
    @property
    def connected(self) -> bool:
        return self._rospy is not None

    @property
    def uses_sim_time(self) -> bool:
        return self._sim

    @property
    def node_name(self) -> str:
        """The fully resolved name of this process's node (after :meth:`connect`)."""
        return self._rospy.get_name() if self._rospy else ""

    def connect(self) -> None:
        global _node
        if self.connected:
            return
        s = self.settings
        rospy = load_rospy(self.by)
        uri, source = resolve_master_uri(s.master_uri)
        if _node is not None:
            self._join_existing(rospy, uri)
            return
        wait_for_master(uri, s.connect_timeout_s, source)
        os.environ["ROS_MASTER_URI"] = uri  # rospy reads it from here (and only here)
        if s.ros_ip:
            os.environ["ROS_IP"] = s.ros_ip
        sim = self._sim_time(uri)
        # disable_signals: Ctrl-C and SIGTERM stay oslkit's (a zero Twist on every way out)
        with _root_logging_kept():
            rospy.init_node(s.node_name, argv=["oslkit"], anonymous=s.anonymous,
                            disable_signals=True)
        _node = (rospy.get_name(), uri, sim)
        self._rospy, self._sim = rospy, sim
        log.info("ROS 1 node %s joined the master at %s (%s)%s", rospy.get_name(), uri, source,
                 "; clock: /clock (use_sim_time)" if sim else "")

    def _sim_time(self, uri: str) -> bool:
        """Whether the node will follow ``/clock``: the master's ``/use_sim_time``; a configured
        value sets that parameter where it is unset and must agree with it where it is set
        (the other nodes on the master read it too)."""
        want, proxy = self.settings.use_sim_time, _master(uri, self.settings.connect_timeout_s)
        code, _, value = proxy.getParam(_CALLER, "/use_sim_time")
        if code != 1:  # unset
            if want:
                proxy.setParam(_CALLER, "/use_sim_time", True)
            return bool(want)
        if want is not None and bool(want) != bool(value):
            raise ConfigError(f"{self.by}: use_sim_time={str(bool(want)).lower()}, but the "
                              f"master at {uri} has /use_sim_time={str(bool(value)).lower()}, "
                              f"which its other nodes follow; set the parameter before they start "
                              f"(rosparam set /use_sim_time …) or leave use_sim_time unset")
        return bool(value)

    def _join_existing(self, rospy: Any, uri: str) -> None:
        name, node_uri, sim = _node  # type: ignore[misc]
        if uri != node_uri:
            raise ConfigError(f"{self.by}: this process already runs the ROS 1 node {name} on "
                              f"{node_uri}, and rospy allows one node per process; it cannot also "
                              f"join {uri}")
        want = self.settings.use_sim_time
        if want is not None and bool(want) != sim:
            raise ConfigError(f"{self.by}: this process's ROS 1 node {name} started with "
                              f"use_sim_time={str(sim).lower()}, and rospy fixes that when a node "
                              f"starts; run with the same use_sim_time")
        self._rospy, self._sim = rospy, sim

    def shutdown(self) -> None:
        for handle in reversed(self._open):
            handle.close()
        self._open = []
        self._rospy = None

    # ------------------------------------------------------------------ topics and time
    def _require(self) -> Any:
        if self._rospy is None:
            raise RuntimeError("Ros1Transport is not connected: call connect() first")
        return self._rospy

    def message(self, type_name: str) -> type:
        return load_message(type_name, by=self.by)

    def _cls(self, msg_type: str | type) -> type:
        return self.message(msg_type) if isinstance(msg_type, str) else msg_type

    def publisher(self, topic: str, msg_type: str | type, *, queue_size: int = 10,
                  latch: bool = False) -> Publisher:
        rospy = self._require()
        pub = _Publisher(rospy.Publisher(topic, self._cls(msg_type), queue_size=queue_size,
                                         latch=latch))
        self._open.append(pub)
        return pub

    def subscribe(self, topic: str, msg_type: str | type,
                  callback: Callable[[Any], None]) -> Subscription:
        rospy = self._require()
        sub = _Subscription(rospy.Subscriber(topic, self._cls(msg_type), callback))
        self._open.append(sub)
        return sub

    def now_s(self) -> float:
        return float(self._require().get_rostime().to_sec())

    def stamp(self) -> Any:
        return self._require().Time.now()

    def stamp_at(self, t_s: float) -> Any:
        return self._require().Time.from_sec(t_s)

    def seconds(self, stamp: Any) -> float:
        return float(stamp.to_sec())
