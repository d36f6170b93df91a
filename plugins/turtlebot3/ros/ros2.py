"""The ROS 2 transport, over rclpy (the ``ros2`` extra's wheels, or a sourced Humble/Jazzy).

:class:`Ros2Transport` holds an rclpy **context of its own**, one node in it and a
``SingleThreadedExecutor`` spinning that node in a daemon thread, so callbacks run while the
loop waits (as rospy's threads do for ROS 1). Unlike rospy, rclpy allows many nodes per
process: each transport is independent, and :meth:`~Ros2Transport.shutdown` destroys its node
and shuts its context down.

ROS 2 has no master: nodes find each other by DDS discovery within a **domain**
(``ros_domain_id``, else ``ROS_DOMAIN_ID``, else 0), on the local network or, with
``localhost_only``, on this machine only. The middleware reads the discovery range from the
environment only, so ``localhost_only`` is handed to it there before the context starts:
``ROS_AUTOMATIC_DISCOVERY_RANGE`` (Iron and later: Jazzy) and, for Humble's rclpy,
``ROS_LOCALHOST_ONLY``. ``use_sim_time`` is this node's own parameter (there is no master's
``/use_sim_time``): on, the node's clock follows ``/clock`` (``rosgraph_msgs/Clock``).

QoS: publishers and subscriptions are ``KEEP_LAST`` (a publisher's depth is its
``queue_size``, a subscription's ``qos_depth``), ``reliable`` by default — what
``turtlebot3_node`` publishes ``/odom`` with (``rclcpp::QoS(KeepLast(10))``) and subscribes
``cmd_vel`` with — and best effort for the topics in ``best_effort_topics`` (a publisher with
the sensor-data QoS, which a reliable subscription would never match). ``latch`` is
``TRANSIENT_LOCAL`` durability.
"""

from __future__ import annotations

import logging
import os
import threading
import uuid
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Callable, Optional

from oslkit.extras import MissingDependencyError
from oslkit.errors import ConfigError

from .loader import PIP_INSTALL_ROS2, load_rclpy, load_ros2_message
from .logs import RCL_LOG_ARGS
from .transport import Publisher, Subscription, Transport

__all__ = ["Reliability", "Ros2Settings", "Ros2Transport", "discovery_environment"]

log = logging.getLogger(__name__)

#: the ROS domain ids that map to valid DDS ports on Linux (ROS 2 docs: 0–101 and 215–232
#: are safe from the ephemeral port range)
MAX_DOMAIN_ID = 232


class Reliability(str, Enum):
    """The QoS reliability of topics."""

    reliable = "reliable"
    best_effort = "best_effort"


@dataclass
class Ros2Settings:
    """How to join the ROS 2 graph.

    Attributes:
        ros_domain_id: the DDS domain (0–232; the robot's ``ROS_DOMAIN_ID``); None: this
            environment's ``ROS_DOMAIN_ID``, else 0.
        localhost_only: discover nodes on this machine only (true) or on the network (false);
            None: as this environment says (``ROS_AUTOMATIC_DISCOVERY_RANGE``,
            ``ROS_LOCALHOST_ONLY``).
        node_name: this node's name.
        anonymous: append a unique suffix to ``node_name`` (several oslkit runs on one graph).
        use_sim_time: this node's ``use_sim_time`` parameter: follow ``/clock``; None: off
            (ROS 2's default).
        connect_timeout_s: ROS 2 has no master to wait for; components that wait for peers
            (the actuator for the base) have timeouts of their own. Kept so one platform
            config serves both ROS versions.
        qos_depth: the history depth of subscriptions.
        qos_reliability: ``reliable`` (default) or ``best_effort``, for every topic.
        best_effort_topics: subscriptions on these topics are best effort whatever
            ``qos_reliability`` says (publishers with the sensor-data QoS).
    """

    ros_domain_id: Optional[int] = None
    localhost_only: Optional[bool] = None
    node_name: str = "oslkit"
    anonymous: bool = False
    use_sim_time: Optional[bool] = None
    connect_timeout_s: float = 5.0
    qos_depth: int = 10
    qos_reliability: Reliability = Reliability.reliable
    best_effort_topics: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        check_ros2_settings(self)


def check_ros2_settings(s: Any) -> None:
    """The checks of :class:`Ros2Settings`' fields, on any object that has them."""
    if s.ros_domain_id is not None and not 0 <= int(s.ros_domain_id) <= MAX_DOMAIN_ID:
        raise ConfigError(f"ros_domain_id must be in 0…{MAX_DOMAIN_ID} (the robot's "
                          f"ROS_DOMAIN_ID), got {s.ros_domain_id}")
    if s.qos_depth < 1:
        raise ConfigError(f"qos_depth must be >= 1, got {s.qos_depth}")
    if not isinstance(s.qos_reliability, Reliability):
        try:
            s.qos_reliability = Reliability(s.qos_reliability)
        except ValueError:
            raise ConfigError(f"qos_reliability must be reliable or best_effort, got "
                              f"{s.qos_reliability!r}") from None
    if not s.node_name or "/" in s.node_name.strip("/"):
        raise ConfigError(f"node_name must be a plain ROS name such as oslkit, got "
                          f"{s.node_name!r}")


def _humble_era() -> bool:
    """Whether the rclpy here predates ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (Humble: rclpy 3.x;
    Iron brought the variable with rclpy 4)."""
    distro = os.environ.get("ROS_DISTRO", "").lower()
    if distro:
        return distro in ("foxy", "galactic", "humble")
    try:
        from importlib.metadata import version

        return int(version("rclpy").split(".")[0]) < 4
    except Exception:  # no metadata (an unusual install): set both variables
        return True


def discovery_environment(localhost_only: Optional[bool],
                          env: Optional[dict[str, str]] = None) -> dict[str, str]:
    """The environment variables that give the middleware this discovery range (empty for
    None: the environment decides). Humble reads ``ROS_LOCALHOST_ONLY``; Iron and later
    read ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and warn about ``ROS_LOCALHOST_ONLY=1``."""
    if localhost_only is None:
        return {}
    env = os.environ if env is None else env
    out = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST" if localhost_only else "SUBNET"}
    if _humble_era() or (not localhost_only and env.get("ROS_LOCALHOST_ONLY") == "1"):
        out["ROS_LOCALHOST_ONLY"] = "1" if localhost_only else "0"
    return out


class _Publisher:
    def __init__(self, transport: "Ros2Transport", pub: Any) -> None:
        self._transport, self._pub = transport, pub

    def publish(self, msg: Any) -> None:
        pub = self._pub
        if pub is None:
            raise RuntimeError("this ROS 2 publisher is closed")
        pub.publish(msg)

    def subscriber_count(self) -> int:
        pub = self._pub
        return int(pub.get_subscription_count()) if pub is not None else 0

    def flush(self, timeout_s: float) -> bool:
        # rclpy's publish hands the message to the middleware before it returns
        return True

    def close(self) -> None:
        pub, self._pub = self._pub, None
        if pub is not None:
            self._transport._destroy(pub)


class _Subscription:
    def __init__(self, transport: "Ros2Transport", sub: Any, topic: str) -> None:
        self._transport, self._sub, self.topic = transport, sub, topic

    def publisher_count(self) -> int:
        node = self._transport._node
        if self._sub is None or node is None:
            return 0
        return int(node.count_publishers(self.topic))

    def close(self) -> None:
        sub, self._sub = self._sub, None
        if sub is not None:
            self._transport._destroy(sub)


class Ros2Transport(Transport):
    """:class:`~.transport.Transport` over rclpy; ``by`` names what asked for it in errors."""

    ros_version = 2

    def __init__(self, settings: Ros2Settings | None = None, *, by: str = "platform=ros2") -> None:
        self.settings = settings or Ros2Settings()
        self.by = by
        self._rclpy: Any = None
        self._context: Any = None
        self._node: Any = None
        self._executor: Any = None
        self._spinner: threading.Thread | None = None
        self._open: list[_Publisher | _Subscription] = []
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ connection
    @property
    def connected(self) -> bool:
        return self._node is not None

    @property
    def uses_sim_time(self) -> bool:
        return bool(self.settings.use_sim_time)

    @property
    def node_name(self) -> str:
        """The fully qualified name of this transport's node (after :meth:`connect`)."""
        return self._node.get_fully_qualified_name() if self._node is not None else ""

    @property
    def domain_id(self) -> int:
        """The domain this transport joins (or would join)."""
        if self.settings.ros_domain_id is not None:
            return int(self.settings.ros_domain_id)
        try:
            return int(os.environ.get("ROS_DOMAIN_ID", "") or 0)
        except ValueError:
            raise ConfigError(f"{self.by}: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']!r} is not a "
                              f"number; set it to the robot's domain (0…{MAX_DOMAIN_ID}) or set "
                              f"platform.ros_domain_id") from None

    def connect(self) -> None:
        if self.connected:
            return
        s = self.settings
        rclpy = load_rclpy(self.by)
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        domain = self.domain_id
        # the middleware reads the discovery range from the environment only (docs/ros.md)
        os.environ.update(discovery_environment(s.localhost_only))
        context = Context()
        try:
            # args: not this process's command line (Hydra's overrides are not --ros-args);
            # rcl's own log file off: its messages reach this process's stderr, warnings and
            # errors only (rcutils has no way into Python's logging: docs/ros.md)
            rclpy.init(args=["oslkit", "--ros-args", "--disable-external-lib-logs",
                             *RCL_LOG_ARGS], context=context, domain_id=domain)
        except Exception as exc:  # RCLError: e.g. no middleware library (rmw) installed
            raise MissingDependencyError(
                f"{self.by} needs ROS 2 (rclpy with a middleware), which is installed but fails "
                f"to start ({type(exc).__name__}: {exc}); reinstall it: {PIP_INSTALL_ROS2}"
            ) from None
        name = s.node_name.strip("/")
        if s.anonymous:
            name = f"{name}_{uuid.uuid4().hex[:8]}"
        try:
            node = rclpy.create_node(
                name, context=context,
                parameter_overrides=[Parameter("use_sim_time", value=bool(s.use_sim_time))])
        except Exception:
            context.try_shutdown()
            raise
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        self._rclpy, self._context, self._node, self._executor = rclpy, context, node, executor
        self._spinner = threading.Thread(target=self._spin, name=f"ros2-{name}", daemon=True)
        self._spinner.start()
        log.info("ROS 2 node %s up in domain %d (%s)%s", node.get_fully_qualified_name(), domain,
                 "localhost only" if s.localhost_only else
                 "network" if s.localhost_only is False else "discovery as the environment says",
                 "; clock: /clock (use_sim_time)" if s.use_sim_time else "")

    def _spin(self) -> None:
        executor, context = self._executor, self._context
        try:
            while context.ok() and self._executor is executor:
                executor.spin_once(timeout_sec=0.1)
        except Exception as exc:  # shut down under the executor: the transport is closing
            if self._executor is executor and context.ok():
                log.exception("ROS 2 executor stopped: %s", exc)

    def shutdown(self) -> None:
        """Close every publisher and subscription, stop the executor, destroy the node and
        shut the context down (harmless twice)."""
        with self._lock:
            handles, self._open = self._open, []
        for handle in reversed(handles):
            handle.close()
        node, executor, context = self._node, self._executor, self._context
        spinner = self._spinner
        self._node = self._executor = self._context = self._spinner = None
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if spinner is not None:
            spinner.join(timeout=5.0)
        if node is not None:
            node.destroy_node()
        if context is not None:
            context.try_shutdown()

    def _destroy(self, entity: Any) -> None:
        node = self._node
        if node is None:
            return
        if hasattr(entity, "get_subscription_count"):
            node.destroy_publisher(entity)
        else:
            node.destroy_subscription(entity)

    # ------------------------------------------------------------------ topics and time
    def _require(self) -> Any:
        if self._node is None:
            raise RuntimeError("Ros2Transport is not connected: call connect() first")
        return self._node

    def message(self, type_name: str) -> type:
        return load_ros2_message(type_name, by=self.by)

    def _cls(self, msg_type: str | type) -> type:
        return self.message(msg_type) if isinstance(msg_type, str) else msg_type

    def _qos(self, depth: int, best_effort: bool, latch: bool = False) -> Any:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1, int(depth)),
                          reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                          else ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if latch
                          else DurabilityPolicy.VOLATILE)

    def _best_effort(self, topic: str) -> bool:
        s = self.settings
        return (s.qos_reliability == Reliability.best_effort
                or topic in s.best_effort_topics or "/" + topic.lstrip("/") in s.best_effort_topics)

    def publisher(self, topic: str, msg_type: str | type, *, queue_size: int = 10,
                  latch: bool = False) -> Publisher:
        node = self._require()
        best_effort = self.settings.qos_reliability == Reliability.best_effort
        pub = _Publisher(self, node.create_publisher(self._cls(msg_type), topic,
                                                     self._qos(queue_size, best_effort, latch)))
        with self._lock:
            self._open.append(pub)
        return pub

    def subscribe(self, topic: str, msg_type: str | type,
                  callback: Callable[[Any], None]) -> Subscription:
        node = self._require()
        qos = self._qos(self.settings.qos_depth, self._best_effort(topic))
        sub = _Subscription(self, node.create_subscription(self._cls(msg_type), topic, callback,
                                                           qos), node.resolve_topic_name(topic))
        with self._lock:
            self._open.append(sub)
        return sub

    def now_s(self) -> float:
        return self._require().get_clock().now().nanoseconds * 1e-9

    def stamp(self) -> Any:
        return self._require().get_clock().now().to_msg()

    def stamp_at(self, t_s: float) -> Any:
        from builtin_interfaces.msg import Time

        sec = int(t_s // 1)
        return Time(sec=sec, nanosec=min(int(round((t_s - sec) * 1e9)), 999_999_999))

    def seconds(self, stamp: Any) -> float:
        return float(stamp.sec) + float(stamp.nanosec) * 1e-9
