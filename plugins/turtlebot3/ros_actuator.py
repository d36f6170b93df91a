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

Between trials (:meth:`reset`) the robot gets to the next start: the operator carries it there
and presses Enter (``prompt``), or it drives there itself (``return_to_start``: a turn on the
spot to face the start, the straight line to it with the same heading controller, then a turn
on the spot to the start heading), or it is trusted to stand there.

Safety: a watchdog thread publishes a zero Twist at once when odometry is older than
``odom_max_age_s`` (the next :meth:`apply` then raises :class:`OdometryStaleError`, a
:class:`~oslkit.errors.TrialAborted`: the trial ends ``aborted`` and the run goes on to the next
reset, which waits for fresh odometry) or when no command came for ``command_timeout_s`` (the
loop is busy, or the episode ended; the base would keep its last velocity) — unless
``while_deciding=hold``, which keeps driving the last command for up to ``max_hold_s`` while the
loop waits for a slow decision. A zero Twist is also sent after each reset, when :meth:`apply`
fails (any exception, Ctrl-C included), and on :meth:`close`. With ``operator_keys`` the
operator's ``a`` Enter aborts the trial and ``q`` Enter stops the run (:mod:`.operator`).

A veto that ends trials (the geofence's :class:`~oslkit.errors.TrialAborted`) stops their robots
on its own path, before the loop hears of it: the actuator wraps the ``override_command`` hook
(a session registers a component with hook implementations as an observer of its run); and an
episode that ends otherwise (success, timeout) stops its robot first thing in
``on_episode_end``, ahead of the recorders.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, ClassVar, Iterator, Sequence

import numpy as np

from oslkit import hookimpl
from oslkit.errors import ConfigError, ServiceError, TrialAborted
from oslkit.interfaces import Actuator
from oslkit.types import Command, RobotState

from .sim_base import BURGER_MAX_ANGULAR_RADPS, BURGER_MAX_LINEAR_MPS, topic_in
from .unicycle import (TurnSpeed, UnicycleConfig, forward_speed, heading_rate,
                       integrate_unicycle, wrap_angle)

__all__ = ["OdometryStaleError", "Turtlebot3Actuator", "Turtlebot3Config"]

log = logging.getLogger(__name__)

#: how long :meth:`Turtlebot3Actuator.close` waits for its final zero Twist to leave
FLUSH_TIMEOUT_S = 1.0
#: how long a stop waits for its zero Twist to leave. ROS 1's publisher hands each message to a
#: thread of its own through a one-message queue (``queue_size=1``): a thread that waits for
#: the interpreter while the loop computes, so that the next command published within those
#: milliseconds (the next trial's first step) would take the zero's place, and the base
#: never sees it — on a busy machine the benchmark saw the stop delayed by seconds so
STOP_FLUSH_S = 0.05

POSE_TYPES = ("nav_msgs/Odometry", "geometry_msgs/PoseStamped",
              "geometry_msgs/PoseWithCovarianceStamped")


class OdometryStaleError(TrialAborted):
    """The robot's pose stopped arriving during a trial (the robot was stopped first): the
    trial ends ``aborted``."""


class WhileDeciding(str, Enum):
    """What the robot does while the loop waits (an LLM decision that outlasts a step)."""

    #: stop after ``command_timeout_s`` without a command, and wait
    stop = "stop"
    #: go on driving the last command (its heading and speed) for up to ``max_hold_s``
    hold = "hold"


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
        while_deciding: ``stop`` or ``hold`` (see :class:`WhileDeciding`); ``max_hold_s``
            bounds ``hold``.
        prompt: ask the operator (standard input) to put the robot at each start and press
            Enter; false trusts that it stands there.
        return_to_start: drive to each start after the first (turn on the spot to face it,
            then drive at ``return_speed_mps``; within ``return_tolerance_m`` and
            ``return_heading_tolerance_deg``, in at most ``return_timeout_s``) instead of
            asking.
        operator_keys: listen to the operator's keys during trials (``a`` Enter aborts the
            trial, ``q`` Enter stops the run).
        starts: the arena's named starts, ``{name: S1, position: [x, y]}`` (map units), so
            that a prompt says "S2" (``+setup=turtlebot3`` takes them from the arena file).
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
    while_deciding: WhileDeciding = WhileDeciding.stop
    max_hold_s: float = 5.0
    prompt: bool = False
    return_to_start: bool = False
    return_speed_mps: float = 0.15
    return_tolerance_m: float = 0.05
    return_heading_tolerance_deg: float = 5.0
    return_timeout_s: float = 180.0
    operator_keys: bool = False
    starts: list[Any] = field(default_factory=list)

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
        if not 0 < self.return_speed_mps <= self.max_linear_speed_mps:
            raise ValueError(f"return_speed_mps must be in (0, max_linear_speed_mps="
                             f"{self.max_linear_speed_mps}], got {self.return_speed_mps}")
        for name in ("heading_gain_per_s", "control_rate_hz", "odom_max_age_s",
                     "command_timeout_s", "connect_timeout_s", "max_hold_s",
                     "return_tolerance_m", "return_heading_tolerance_deg", "return_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Turtlebot3Actuator(Actuator):
    """Drives Turtlebot3s over a ROS platform's transport, ROS 1 or ROS 2 (one per ``robots``
    entry)."""

    Config = Turtlebot3Config
    #: the contract check builds it with the ros1 platform (its own local master)
    contract_slots: ClassVar[dict[str, str]] = {"platform": "ros1"}

    def __init__(self, config: Turtlebot3Config, context: Any) -> None:
        super().__init__(config, context)
        platform = context.platform
        self.transport = getattr(platform, "transport", None)
        if self.transport is None:
            raise ConfigError(f"actuator=turtlebot3 drives the robot over ROS and needs "
                              f"platform=ros1 or platform=ros2, but the run's platform is "
                              f"{getattr(platform, 'name', '') or type(platform).__name__}: set "
                              f"platform=ros1 or platform=ros2 (or use +setup=turtlebot3)")
        self.platform = platform
        self.area = context.world.area
        self.unit_m = self.area.unit_m
        self.dt_s = float(context.dt_s)
        self.substeps = max(1, round(self.dt_s * config.control_rate_hz))
        self.h = self.dt_s / self.substeps
        n = len(config.robots)
        self._lock = threading.Lock()
        # held while a Twist is published and while the watchdog flags a fault: no drive
        # command can follow the watchdog's zero Twist
        self._cmd_lock = threading.RLock()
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
        self._hold: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._last_hold_t = -math.inf
        self._placed = False  # whether the arena pose is known (a first reset happened)
        self._rows: dict[int, int] = {}  # trial id → the robot (row of the batch) it runs on
        self._console: Any = None
        self._fault_type: type[TrialAborted] = OdometryStaleError
        # the run's real sensors (built before the actuator): the watchdog stops the robot as
        # soon as one goes quiet, not at the next step's read
        self._watched = [c for c in (context.components or {}).values()
                         if callable(getattr(c, "stale_reason", None))]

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

    def stop_robots(self, rows: Sequence[int] | None = None) -> None:
        """A zero Twist to every robot, or to the robots ``rows`` of the batch, now, and a
        short wait until it has left (:data:`STOP_FLUSH_S`; harmless when nothing is open)."""
        every = rows is None or set(range(self._batch)) <= set(rows)
        pubs = self._pubs if every else [self._pubs[int(i)] for i in rows
                                         if 0 <= int(i) < len(self._pubs)]
        if pubs and self.transport.connected:
            try:
                for pub in pubs:
                    pub.publish(self._Twist())
                self._flush(pubs)
            except Exception:  # a shut-down transport: the robot side's dead-man takes over
                log.exception("turtlebot3: could not publish a zero Twist")
        if every:
            self._moving = False

    @staticmethod
    def _flush(pubs: Sequence[Any]) -> None:
        """Wait (at most :data:`STOP_FLUSH_S` in all) until the zero Twists have left."""
        for pub in pubs:
            if not pub.flush(STOP_FLUSH_S):
                log.debug("turtlebot3: a zero Twist had not left after %g s", STOP_FLUSH_S)
                return

    def halt(self, rows: Sequence[int] | None = None) -> None:
        """Stop the robots ``rows`` (None: all) now, under the command lock (no control
        sub-step of the watchdog's can slip in between): the stop of a trial that ended, on
        the veto's or the episode's path."""
        with self._cmd_lock:
            self.stop_robots(rows)

    # ------------------------------------------------------------------ the loop's hooks
    # A session registers a component that implements hooks as an observer of its run. These
    # stop the robots on the veto's and the episode's own path: the loop calls stop() only
    # after the trial's bookkeeping and every on_episode_end observer (the recorders writing
    # the trial), and the base drives on with its last Twist until then — 168 ms of wall time
    # on a busy machine, 27 cm at 20x /clock, past the geofence and the wall (issue 20).

    @hookimpl(wrapper=True)
    def override_command(self, observation: Any, command: Any) -> Iterator[None]:
        """Around every veto (the geofence, an e-stop): one that ends trials (raises
        TrialAborted) has their robots stopped before the exception reaches the loop; any
        other exception stops them all."""
        try:
            return (yield)
        except TrialAborted as abort:
            ids = abort.agent_ids
            self.halt(None if ids is None else [int(i) for i in np.atleast_1d(ids)])
            raise
        except BaseException:
            self.halt()
            raise

    @hookimpl
    def on_episode_start(self, trial_ids: Sequence[int], state: Any) -> None:
        """Which robot runs which trial (results name trials, the publishers robots)."""
        self._rows = {int(t): i for i, t in enumerate(trial_ids)}

    @hookimpl(tryfirst=True)
    def on_episode_end(self, results: Sequence[Any]) -> None:
        """Stop the robots whose trials ended (success, timeout, the map left), ahead of the
        recorders; the others of a batch drive on."""
        rows = [self._rows[r.trial] for r in results if r.trial in self._rows]
        if rows:
            self.halt(rows)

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
                self._flag(OdometryStaleError,
                           f"actuator=turtlebot3: the pose on "
                           f"{topic_in(c.robots[i], c.pose_topic)} is {ages[i]:.2f} s old "
                           f"(odom_max_age_s {c.odom_max_age_s:g}); the robot was stopped")
            elif self._fault is None and self._stale_sensor():
                continue
            elif self._moving and now - self._last_cmd_t > c.command_timeout_s:
                if (c.while_deciding == WhileDeciding.hold and self._hold is not None
                        and now - self._last_cmd_t <= c.max_hold_s):
                    if now - self._last_hold_t >= self.h:
                        self._drive(*self._hold)
                        self._last_hold_t = now
                    continue
                log.debug("turtlebot3: no command for %.2f s; stopping", now - self._last_cmd_t)
                self.stop_robots()

    def _stale_sensor(self) -> bool:
        """Stop the robot and flag the fault when a watched sensor went quiet."""
        for sensor in self._watched:
            reason = sensor.stale_reason()
            if reason is not None:
                self._flag(TrialAborted, f"{reason}; the robot was stopped")
                return True
        return False

    def _flag(self, kind: type[TrialAborted], reason: str) -> None:
        """The watchdog's stop: the fault first, then the zero Twist, under the command lock,
        so that a control sub-step already past its check cannot drive after it."""
        with self._cmd_lock:
            self._fault_type, self._fault = kind, reason
            self.stop_robots()
        log.error("turtlebot3: %s", reason)

    def _drive(self, target: np.ndarray, commanded: np.ndarray, active: np.ndarray,
               turn_speed: TurnSpeed | None = None) -> None:
        """One control sub-step toward heading ``target`` at speed ``commanded`` (none once
        the watchdog has flagged a fault)."""
        c = self.config
        _, theta = self._arena_pose()
        err = wrap_angle(target - theta)
        w = heading_rate(err, self.h, gain_per_s=c.heading_gain_per_s,
                         max_angular_speed_radps=c.max_angular_speed_radps)
        v = forward_speed(commanded, err, turn_speed or c.turn_speed)
        with self._cmd_lock:
            if self._fault is None:
                self._publish(np.where(active, v, 0.0), np.where(active, w, 0.0))

    def _check(self) -> None:
        """Before each sub-step: a stale pose or the operator's abort ends the trial; ``q``
        stops the run."""
        if self._fault is not None:
            self.stop_robots()
            raise self._fault_type(self._fault)
        if self._console is not None:
            if self._console.take_abort():
                self.stop_robots()
                raise TrialAborted("the operator aborted the trial (a, Enter)")
            self._console.check_quit()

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
    def _fresh_pose(self, n: int) -> bool:
        """Whether every robot's pose is younger than ``odom_max_age_s``."""
        now = self.platform.now_s()
        with self._lock:
            return bool(np.all(now - self._odom_t[:n] <= self.config.odom_max_age_s))

    def _start_label(self, position: np.ndarray, heading_rad: float) -> str:
        """'S2 = (5.40, 0.90) m facing 180°' for the operator."""
        where = ""
        x, y = float(position[0]), float(position[1])
        for start in self.config.starts:
            if np.allclose(np.asarray(start["position"], dtype=float), (x, y)):
                where = f"{start['name']} = "
        return (f"{where}({x * self.unit_m:.2f}, {y * self.unit_m:.2f}) m facing "
                f"{math.degrees(heading_rad) % 360:.0f}°")

    def _go_to(self, goal: np.ndarray, heading: np.ndarray) -> None:
        """Drive every robot of the batch to ``goal`` (n, 2 map units) and turn it to
        ``heading`` (n,), with the heading controller: a turn on the spot to face the goal,
        the straight line to it at ``return_speed_mps``, a turn on the spot to ``heading``."""
        self._armed = True  # the watchdog guards the drive too
        try:
            self._approach(goal, heading)
        except TrialAborted as exc:  # between trials there is no trial to abort: stop the run
            raise ServiceError(f"{exc} (while driving to the next start)") from None
        finally:
            self._armed = False
            self.stop_robots()

    def _approach(self, goal: np.ndarray, heading: np.ndarray) -> None:
        """The drive's control loop (see :meth:`_go_to`)."""
        c = self.config
        tol_units = c.return_tolerance_m / self.unit_m
        tol_rad = math.radians(c.return_heading_tolerance_deg)
        active = np.ones(len(goal), dtype=bool)
        facing = np.zeros(len(goal), dtype=bool)  # turned toward the goal: the drive may start
        t = self.platform.now_s()
        deadline = t + c.return_timeout_s
        while True:
            self._check()
            xy, theta = self._arena_pose()
            d = goal - xy
            dist = np.hypot(d[:, 0], d[:, 1])
            there = dist <= tol_units
            target = np.where(there, heading, np.arctan2(d[:, 1], d[:, 0]))
            err = wrap_angle(target - theta)
            if np.all(there & (np.abs(err) <= tol_rad)):
                break
            if self.platform.now_s() > deadline:
                raise ServiceError(
                    f"actuator=turtlebot3: return_to_start did not reach "
                    f"{self._start_label(goal[0], float(heading[0]))} within "
                    f"{c.return_timeout_s:g} s ({dist.max() * self.unit_m:.2f} m away); "
                    f"the robot was stopped")
            if not self.area.contains(xy).all():
                raise ServiceError(
                    f"actuator=turtlebot3: return_to_start left the arena at "
                    f"({xy[0, 0] * self.unit_m:.2f}, {xy[0, 1] * self.unit_m:.2f}) m on its "
                    f"way to {self._start_label(goal[0], float(heading[0]))}; the robot "
                    f"was stopped: put it back by hand")
            # turn on the spot to face the goal first, then drive: the arena is a rectangle,
            # so the straight line between two points inside it stays inside; a drive that
            # turns as it goes bends outward, and from the margin, where a geofenced trial
            # ends facing the wall, that bend crosses it
            facing |= np.abs(err) <= tol_rad
            # slow down on the last stretch: no overshoot at 10 Hz
            speed = np.where(there | ~facing, 0.0,
                             np.minimum(c.return_speed_mps, dist * self.unit_m / (2 * self.h)))
            # slower while the goal is off to the side, on the spot beyond 90°: the path
            # is near the straight line (inside the arena) and cannot orbit the goal
            self._drive(target, speed, active, TurnSpeed.cosine)
            self._last_cmd_t = self.platform.now_s()
            self._moving = True
            t += self.h
            self.transport.sleep_until(t)

    def reset(self, position: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        """The robots get to these arena poses (operator, own drive, or trusted: see the
        module's docstring); odometry is measured from there."""
        n, c = len(position), self.config
        if n > len(c.robots):
            raise ConfigError(f"actuator=turtlebot3 drives {len(c.robots)} robot(s) "
                              f"(robots={list(c.robots)}) but the batch has {n} trials: set "
                              f"episode.batch_size=1 (one trial at a time) or name more robots")
        self._open()
        if c.operator_keys or c.prompt:
            from .operator import console

            self._console = console()
        self._armed = False
        self._hold = None
        self.stop_robots()
        self._fault = None
        position = np.asarray(position, dtype=np.float64)
        heading_rad = np.asarray(heading_rad, dtype=np.float64)
        self.transport.wait_for(lambda: self._fresh_pose(n), c.connect_timeout_s,
                                f"a pose younger than {c.odom_max_age_s:g} s on "
                                f"{topic_in(c.robots[0], c.pose_topic)} ({c.pose_type}): is the "
                                f"robot's bringup running?")
        self.transport.wait_for(lambda: all(p.subscriber_count() > 0 for p in self._pubs[:n]),
                                c.connect_timeout_s,
                                f"the robot to subscribe {topic_in(c.robots[0], c.cmd_vel_topic)}")
        driven = c.return_to_start and self._placed and n == self._batch
        if driven:
            log.info("turtlebot3: driving to the start %s",
                     self._start_label(position[0], float(heading_rad[0])))
            self._go_to(position, heading_rad)
        elif c.prompt:
            for i in range(n):
                robot = f" robot {c.robots[i]!r}" if len(c.robots) > 1 else " the robot"
                self._console.wait_for_enter(
                    f"put{robot} at {self._start_label(position[i], float(heading_rad[i]))}")
        if not driven:  # the robot stands at the start: odometry counts from here
            with self._lock:
                self._origin[:n] = self._odom[:n]
            self._start[:n, :2] = position
            self._start[:n, 2] = heading_rad
        self._batch = n
        self._placed = True
        if self._console is not None:
            self._console.take_abort()  # a key pressed between trials does not abort the next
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
        self._hold = (target, commanded, active)
        try:
            t0 = self._step_start()
            for k in range(self.substeps):
                self._check()
                self._drive(target, commanded, active)
                self._last_cmd_t = self.platform.now_s()
                self._moving = True
                self.transport.sleep_until(t0 + (k + 1) * self.h)
            self._check()
        except BaseException:
            self.stop_robots()
            raise
        return self.state

    def _step_start(self) -> float:
        """The step's start on the platform's clock: the paced platform's schedule (so that the
        last sub-step ends when the next step is due, and lateness does not add up step after
        step), or now when apply() runs off the schedule (more than a sub-step since)."""
        now = self.platform.now_s()
        start = getattr(self.platform, "step_start_s", None)
        return start if start is not None and 0 <= now - start <= self.h else now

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
        for pub in self._pubs:  # the zero Twist leaves before its topic closes
            if not pub.flush(FLUSH_TIMEOUT_S):
                log.warning("turtlebot3: the final zero Twist may not have left within %g s",
                            FLUSH_TIMEOUT_S)
        for handle in self._pubs + self._subs:
            handle.close()
        self._pubs, self._subs = [], []


#: the contract check's simulated bases (one set per process, like the shared master)
_CONTRACT_BASES: list[Any] = []
