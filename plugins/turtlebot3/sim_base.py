"""A simulated Turtlebot3 base on a ROS graph: ``/cmd_vel`` in, ``/odom`` out.

:class:`SimulatedBase` integrates the latest ``geometry_msgs/Twist`` as a unicycle (the exact
arcs of :func:`~.unicycle.arc_step`), within the Burger's own limits (0.22 m/s, 2.84 rad/s), and
publishes ``nav_msgs/Odometry`` at ``odom_rate_hz`` (30 Hz, as ``turtlebot3_bringup``). Like the
real base it keeps its last velocity until told otherwise. It serves the ``turtlebot3``
actuator's contract check (in process) and the tests' simulated robot node
(``tests/turtlebot3/sim_turtlebot.py``, a subprocess that may also publish ``/clock``).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any, Callable

import numpy as np

from .unicycle import arc_step

__all__ = ["BURGER_MAX_ANGULAR_RADPS", "BURGER_MAX_LINEAR_MPS", "SimulatedBase", "topic_in"]

log = logging.getLogger(__name__)

#: the Turtlebot3 Burger's own limits (its firmware clamps cmd_vel to these)
BURGER_MAX_LINEAR_MPS = 0.22
BURGER_MAX_ANGULAR_RADPS = 2.84


def topic_in(namespace: str, topic: str) -> str:
    """``topic`` inside the robot's ROS ``namespace`` (``"" , "/odom"`` → ``/odom``;
    ``"tb3_0", "/odom"`` → ``/tb3_0/odom``)."""
    ns = namespace.strip("/")
    return f"/{ns}/{topic.lstrip('/')}" if ns else topic


class SimulatedBase:
    """One simulated Turtlebot3 on ``transport``, integrating ``cmd_vel`` in a thread.

    Args:
        transport: a connected :class:`~.ros.transport.Transport`.
        namespace: the robot's ROS namespace ("" for ``/cmd_vel``, ``/odom``).
        pose: the start pose (x m, y m, yaw rad) in the odometry frame.
        odom_rate_hz: how often ``/odom`` is published (on ``clock``).
        clock: the simulation's time in seconds (default: the transport's clock).
        on_twist: called with (v, ω) as received, for tests that record ``/cmd_vel``.
    """

    def __init__(self, transport: Any, namespace: str = "", *,
                 pose: tuple[float, float, float] = (0.0, 0.0, 0.0), odom_rate_hz: float = 30.0,
                 clock: Callable[[], float] | None = None,
                 on_twist: Callable[[float, float], None] | None = None) -> None:
        self.transport = transport
        self.namespace = namespace
        self.clock = clock or transport.now_s
        self.odom_period_s = 1.0 / odom_rate_hz
        self.on_twist = on_twist
        self.x, self.y, self.yaw = (float(p) for p in pose)
        self.cmd = (0.0, 0.0)
        #: publish odometry (tests switch it off to trip the actuator's watchdog)
        self.odom_on = True
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._odom: Any = None
        self._sub: Any = None

    def start(self) -> "SimulatedBase":
        self._Odometry = self.transport.message("nav_msgs/Odometry")
        self._odom = self.transport.publisher(topic_in(self.namespace, "/odom"), self._Odometry)
        self._sub = self.transport.subscribe(topic_in(self.namespace, "/cmd_vel"),
                                             "geometry_msgs/Twist", self._on_twist)
        self._thread = threading.Thread(target=self._run, name=f"sim-base{self.namespace}",
                                        daemon=True)
        self._thread.start()
        return self

    def _on_twist(self, msg: Any) -> None:
        v = min(max(float(msg.linear.x), -BURGER_MAX_LINEAR_MPS), BURGER_MAX_LINEAR_MPS)
        w = min(max(float(msg.angular.z), -BURGER_MAX_ANGULAR_RADPS), BURGER_MAX_ANGULAR_RADPS)
        with self._lock:
            self.cmd = (v, w)
        if self.on_twist is not None:
            self.on_twist(float(msg.linear.x), float(msg.angular.z))

    def _integrate(self, h: float) -> None:
        with self._lock:
            v, w = self.cmd
            x, y, yaw = arc_step(np.array([self.x]), np.array([self.y]), np.array([self.yaw]),
                                 np.array([v]), np.array([w]), h)
            self.x, self.y = float(x[0]), float(y[0])
            self.yaw = math.atan2(math.sin(float(yaw[0])), math.cos(float(yaw[0])))

    def _publish(self) -> None:
        msg = self._Odometry()
        msg.header.stamp = self.transport.stamp()
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_footprint"
        with self._lock:
            msg.pose.pose.position.x, msg.pose.pose.position.y = self.x, self.y
            msg.pose.pose.orientation.z = math.sin(self.yaw / 2)
            msg.pose.pose.orientation.w = math.cos(self.yaw / 2)
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = self.cmd
        self._odom.publish(msg)

    def _run(self) -> None:
        last = self.clock()
        next_odom = last
        while not self._stop.is_set():
            now = self.clock()
            if now > last:
                self._integrate(now - last)
                last = now
            if now >= next_odom:
                if self.odom_on:
                    self._publish()
                next_odom = max(next_odom + self.odom_period_s, now)
            time.sleep(0.002)

    def stop(self) -> None:
        """Stop the thread and close the topics (harmless twice)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        for handle in (self._sub, self._odom):
            if handle is not None:
                handle.close()
        self._sub = self._odom = None
