"""``turtlebot3``: the real Turtlebot3, driven over ROS with the simulated ``unicycle``'s controller.

Each step the loop's command (heading φ, speed) becomes ``geometry_msgs/Twist`` messages on
``/cmd_vel``, one per control sub-step (``control_rate_hz``, paced on the platform's clock
within ``dt_s``), from the same saturated heading controller as ``unicycle``
(:func:`~.unicycle.heading_rate`, :func:`~.unicycle.forward_speed`), clamped to the configured
limits (the paper: 0.3 rad/s), which may not exceed the Burger's own 0.22 m/s and 2.84 rad/s.

The pose comes from ``/odom`` (``nav_msgs/Odometry``; or a pose topic such as a motion-capture
``geometry_msgs/PoseStamped`` or AMCL's ``PoseWithCovarianceStamped``). :meth:`reset` says
where the robot stands in the arena; odometry moves after that are rotated and translated into
the arena frame from there.

Safety: a watchdog thread publishes a zero Twist at once when odometry is older than
``odom_max_age_s`` (the next :meth:`apply` then raises :class:`OdometryStaleError`, which stops
the run) or when no command came for ``command_timeout_s`` (the loop is busy, or the episode
ended; the base would keep its last velocity). A zero Twist is also sent after each reset, when
:meth:`apply` fails, and on :meth:`close`.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from oslkit.errors import ConfigError, ServiceError
from oslkit.interfaces import Actuator
from oslkit.types import Command, RobotState

from .sim_base import BURGER_MAX_ANGULAR_RADPS, BURGER_MAX_LINEAR_MPS, topic_in
from .unicycle import (TurnSpeed, UnicycleConfig, forward_speed, heading_rate,
                       integrate_unicycle, wrap_angle)

__all__ = ["OdometryStaleError", "Turtlebot3Actuator", "Turtlebot3Config"]

log = logging.getLogger(__name__)

POSE_TYPES = ("nav_msgs/Odometry", "geometry_msgs/PoseStamped",
              "geometry_msgs/PoseWithCovarianceStamped")


class OdometryStaleError(ServiceError):
    """The robot's pose stopped arriving during a run (the robot was stopped first)."""


@dataclass
class Turtlebot3Config:
    """Topics, limits, the heading controller and the watchdog of the real Turtlebot3.

    Attributes:
        robots: the ROS namespace of each robot of a batch ("" for ``/cmd_vel``; several, e.g.
            ``[tb3_0, tb3_1]``, drive several robots in lockstep).
        cmd_vel_topic: where the Twist goes.
        pose_topic: where the pose comes from, of type ``pose_type``.
        pose_type: one of nav_msgs/Odometry, geometry_msgs/PoseStamped,
            geometry_msgs/PoseWithCovarianceStamped.
        max_angular_speed_radps: ω_max (the paper: 0.3; at most the Burger's 2.84).
        max_linear_speed_mps: the largest |v| (at most the Burger's 0.22).
        heading_gain_per_s: the controller's gain k, as ``unicycle``'s.
        turn_speed: linear speed while turning, as ``unicycle``'s.
        control_rate_hz: Twists per second within a step (sub-steps of dt_s).
        odom_max_age_s: the watchdog's limit on the pose's age.
        command_timeout_s: a zero Twist when no new command came for this long.
        connect_timeout_s: how long :meth:`reset` waits for the first pose and for the base to
            subscribe ``cmd_vel``.
    """

    robots: list[str] = field(default_factory=lambda: [""])
    cmd_vel_topic: str = "/cmd_vel"
    pose_topic: str = "/odom"
    pose_type: str = "nav_msgs/Odometry"
    max_angular_speed_radps: float = 0.3
    max_linear_speed_mps: float = BURGER_MAX_LINEAR_MPS
    heading_gain_per_s: float = 2.0
    turn_speed: TurnSpeed = TurnSpeed.constant
    control_rate_hz: float = 10.0
    odom_max_age_s: float = 0.5
    command_timeout_s: float = 0.5
    connect_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if not 0 < self.max_angular_speed_radps <= BURGER_MAX_ANGULAR_RADPS:
            raise ValueError(f"max_angular_speed_radps must be in (0, {BURGER_MAX_ANGULAR_RADPS}] "
                             f"(the Burger's limit; the paper: 0.3), got "
                             f"{self.max_angular_speed_radps}")
        if not 0 < self.max_linear_speed_mps <= BURGER_MAX_LINEAR_MPS:
            raise ValueError(f"max_linear_speed_mps must be in (0, {BURGER_MAX_LINEAR_MPS}] (the "
                             f"Burger's limit), got {self.max_linear_speed_mps}")
        if self.pose_type not in POSE_TYPES:
            raise ValueError(f"pose_type must be one of {', '.join(POSE_TYPES)}, got "
                             f"{self.pose_type!r}")
        if not self.robots:
            raise ValueError("robots must name at least one namespace (\"\" for /cmd_vel)")
        for name in ("heading_gain_per_s", "control_rate_hz", "odom_max_age_s",
                     "command_timeout_s", "connect_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Turtlebot3Actuator(Actuator):
    """Drives Turtlebot3s over the ``ros1`` platform's transport (one per ``robots`` entry)."""

    Config = Turtlebot3Config
    #: the contract check builds it with the ros1 platform (its own local master)
    contract_slots: ClassVar[dict[str, str]] = {"platform": "ros1"}

    def __init__(self, config: Turtlebot3Config, context: Any) -> None:
        super().__init__(config, context)
        platform = context.platform
        self.transport = getattr(platform, "transport", None)
        if self.transport is None:
            raise ConfigError(f"actuator=turtlebot3 drives the robot over ROS and needs "
                              f"platform=ros1, but the run's platform is "
                              f"{getattr(platform, 'name', '') or type(platform).__name__}: set "
                              f"platform=ros1 (or use +setup=turtlebot3)")
        self.platform = platform
        self.unit_m = context.world.area.unit_m
        self.dt_s = float(context.dt_s)
        self.substeps = max(1, round(self.dt_s * config.control_rate_hz))
        self.h = self.dt_s / self.substeps
        n = len(config.robots)
        self._lock = threading.Lock()
        self._odom = np.full((n, 3), np.nan)       # latest pose (x m, y m, yaw) in odom frame
        self._odom_t = np.full(n, -math.inf)       # when it arrived, on the platform clock
        self._origin = np.zeros((n, 3))            # odom pose at reset
        self._start = np.zeros((n, 3))             # arena pose at reset (map units, rad)
        self._batch = 0
        self._pubs: list[Any] = []
        self._subs: list[Any] = []
        self._Twist: Any = None
        self._last_cmd_t = -math.inf
        self._moving = False
        self._fault: str | None = None
        self._armed = False
        self._stop = threading.Event()
        self._watchdog: threading.Thread | None = None
        self._contract_bases: list[Any] = []

    # ------------------------------------------------------------------ contract support
    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """For contract checks: five simulated bases (namespaces ``contract_0…4``) on this
        process's own local master, the one the ros1 platform's contract example uses."""
        from .ros import Ros1Settings, Ros1Transport
        from .ros.master import shared_master
        from .sim_base import SimulatedBase

        transport = Ros1Transport(Ros1Settings(master_uri=shared_master().uri,
                                               use_sim_time=False, connect_timeout_s=10.0),
                                  by="the turtlebot3 contract check")
        transport.connect()
        names = [f"contract_{i}" for i in range(5)]
        global _CONTRACT_BASES
        if not _CONTRACT_BASES:  # one set per process, like the shared master
            _CONTRACT_BASES = [SimulatedBase(transport, ns).start() for ns in names]
        return {"robots": names, "control_rate_hz": 20.0}

    # ------------------------------------------------------------------ ROS plumbing
    def _open(self) -> None:
        if self._pubs:
            return
        if not self.transport.connected:  # the session connects it; a bare build (contracts)
            self.platform.connect()
        c = self.config
        self._Twist = self.transport.message("geometry_msgs/Twist")
        for i, ns in enumerate(c.robots):
            self._pubs.append(self.transport.publisher(topic_in(ns, c.cmd_vel_topic),
                                                       self._Twist, queue_size=1))
            self._subs.append(self.transport.subscribe(
                topic_in(ns, c.pose_topic), c.pose_type,
                lambda msg, i=i: self._on_pose(i, msg)))
        self._stop.clear()
        self._watchdog = threading.Thread(target=self._watch, name="turtlebot3-watchdog",
                                          daemon=True)
        self._watchdog.start()

    def _on_pose(self, i: int, msg: Any) -> None:
        pose = msg.pose
        pose = getattr(pose, "pose", pose)  # Odometry, PoseWithCovarianceStamped: .pose.pose
        now = self.platform.now_s()
        with self._lock:
            self._odom[i] = (pose.position.x, pose.position.y, _yaw(pose.orientation))
            self._odom_t[i] = now

    def _publish(self, v: np.ndarray, w: np.ndarray) -> None:
        c = self.config
        v = np.clip(v, -c.max_linear_speed_mps, c.max_linear_speed_mps)
        w = np.clip(w, -c.max_angular_speed_radps, c.max_angular_speed_radps)
        for i, pub in enumerate(self._pubs[: len(v)]):
            twist = self._Twist()
            twist.linear.x, twist.angular.z = float(v[i]), float(w[i])
            pub.publish(twist)

    def stop(self) -> None:
        """The session's call on every way out of a run, before the platform disconnects."""
        self.stop_robots()

    def stop_robots(self) -> None:
        """A zero Twist to every robot, now (harmless when nothing is open)."""
        if self._pubs and self.transport.connected:
            n = len(self._pubs)
            try:
                self._publish(np.zeros(n), np.zeros(n))
            except Exception:  # a shut-down transport: the robot side's dead-man takes over
                log.exception("turtlebot3: could not publish a zero Twist")
        self._moving = False

    def _watch(self) -> None:
        """The watchdog: stale pose → stop and flag; no command for a while → stop."""
        c = self.config
        period = min(0.02, c.odom_max_age_s / 5)
        while not self._stop.wait(period):
            if not self._armed or not self.transport.connected:
                continue
            now = self.platform.now_s()
            with self._lock:
                ages = now - self._odom_t[: self._batch]
            if self._fault is None and ages.size and np.max(ages) > c.odom_max_age_s:
                i = int(np.argmax(ages))
                self.stop_robots()
                self._fault = (f"actuator=turtlebot3: the pose on "
                               f"{topic_in(c.robots[i], c.pose_topic)} is {ages[i]:.2f} s old "
                               f"(odom_max_age_s {c.odom_max_age_s:g}); the robot was stopped")
                log.error("%s", self._fault)
            elif self._moving and now - self._last_cmd_t > c.command_timeout_s:
                log.debug("turtlebot3: no command for %.2f s; stopping", now - self._last_cmd_t)
                self.stop_robots()

    def _check(self) -> None:
        if self._fault is not None:
            self.stop_robots()
            raise OdometryStaleError(self._fault)

    # ------------------------------------------------------------------ poses
    def _arena_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (n, 2) map units, heading (n,)) from the latest poses, in new arrays."""
        n = self._batch
        with self._lock:
            odom = self._odom[:n].copy()
        o, s = self._origin[:n], self._start[:n]
        rot = s[:, 2] - o[:, 2]
        dx, dy = odom[:, 0] - o[:, 0], odom[:, 1] - o[:, 1]
        x = s[:, 0] + (np.cos(rot) * dx - np.sin(rot) * dy) / self.unit_m
        y = s[:, 1] + (np.sin(rot) * dx + np.cos(rot) * dy) / self.unit_m
        return np.stack([x, y], axis=1), wrap_angle(s[:, 2] + odom[:, 2] - o[:, 2])

    @property
    def state(self) -> RobotState:
        position, heading = self._arena_pose()
        return RobotState(position, heading)

    # ------------------------------------------------------------------ the actuator
    def reset(self, position: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        """The robots stand at these arena poses now: odometry is measured from here."""
        n, c = len(position), self.config
        if n > len(c.robots):
            raise ConfigError(f"actuator=turtlebot3 drives {len(c.robots)} robot(s) "
                              f"(robots={list(c.robots)}) but the batch has {n} trials: set "
                              f"episode.batch_size=1 (one trial at a time) or name more robots")
        self._open()
        self._armed = False
        self.stop_robots()
        self._batch = n
        self.transport.wait_for(lambda: bool(np.all(np.isfinite(self._odom[:n, 0]))),
                                c.connect_timeout_s,
                                f"the first pose on {topic_in(c.robots[0], c.pose_topic)} "
                                f"({c.pose_type}): is the robot's bringup running?")
        self.transport.wait_for(lambda: all(p.subscriber_count() > 0 for p in self._pubs[:n]),
                                c.connect_timeout_s,
                                f"the robot to subscribe {topic_in(c.robots[0], c.cmd_vel_topic)}")
        with self._lock:
            self._origin[:n] = self._odom[:n]
        self._start[:n, :2] = np.asarray(position, dtype=np.float64)
        self._start[:n, 2] = np.asarray(heading_rad, dtype=np.float64)
        self._fault = None
        self._armed = True
        self.stop_robots()
        return self.state

    def apply(self, command: Command, agent_ids: np.ndarray) -> RobotState:
        """Drive the robots ``agent_ids`` toward their commanded heading for one ``dt_s``
        (the others get a zero Twist); the new poses from odometry."""
        c, n = self.config, self._batch
        ids = np.asarray(agent_ids)
        phi = np.broadcast_to(np.asarray(command.heading_rad, dtype=np.float64), (len(ids),))
        speed = np.broadcast_to(np.asarray(command.speed_mps, dtype=np.float64), (len(ids),))
        target = np.zeros(n)
        commanded = np.zeros(n)
        target[ids], commanded[ids] = phi, np.clip(speed, -c.max_linear_speed_mps,
                                                   c.max_linear_speed_mps)
        active = np.zeros(n, dtype=bool)
        active[ids] = True
        try:
            t0 = self.platform.now_s()
            for k in range(self.substeps):
                self._check()
                _, theta = self._arena_pose()
                err = wrap_angle(target - theta)
                w = heading_rate(err, self.h, gain_per_s=c.heading_gain_per_s,
                                 max_angular_speed_radps=c.max_angular_speed_radps)
                v = forward_speed(commanded, err, c.turn_speed)
                self._publish(np.where(active, v, 0.0), np.where(active, w, 0.0))
                self._last_cmd_t = self.platform.now_s()
                self._moving = True
                self.transport.sleep_until(t0 + (k + 1) * self.h)
            self._check()
        except BaseException:
            self.stop_robots()
            raise
        return self.state

    def predict(self, state: RobotState, command: Command, steps: int = 1) -> RobotState:
        """The arcs the controller would drive (``unicycle``'s maths at this control rate)."""
        c = self.config
        model = UnicycleConfig(max_angular_speed_radps=c.max_angular_speed_radps,
                               heading_gain_per_s=c.heading_gain_per_s,
                               max_linear_speed_mps=c.max_linear_speed_mps,
                               substeps=self.substeps, turn_speed=c.turn_speed)
        n = len(state.heading_rad)
        phi = np.broadcast_to(np.asarray(command.heading_rad, dtype=np.float64), (n,))
        speed = np.broadcast_to(np.asarray(command.speed_mps, dtype=np.float64), (n,))
        xy, theta = np.asarray(state.position, dtype=np.float64), wrap_angle(state.heading_rad)
        for _ in range(steps):
            xy, theta, _ = integrate_unicycle(xy, theta, phi, speed, model, dt_s=self.dt_s,
                                              unit_m=self.unit_m)
        return RobotState(xy, theta)

    def close(self) -> None:
        """A zero Twist, then the topics closed and the watchdog stopped (harmless twice)."""
        self._armed = False
        self.stop_robots()
        self._stop.set()
        if self._watchdog is not None:
            self._watchdog.join(timeout=5)
            self._watchdog = None
        for handle in self._pubs + self._subs:
            handle.close()
        self._pubs, self._subs = [], []


#: the contract check's simulated bases (one set per process, like the shared master)
_CONTRACT_BASES: list[Any] = []
