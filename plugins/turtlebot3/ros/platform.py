"""The ROS platform: a run's connection to a ROS graph (ROS 1 or ROS 2) and its clock.

It holds the transport that the robot's sensors and actuator reach through their build
context (``context.component("platform").transport``): :class:`~.ros1.Ros1Transport` for
``version: 1``, :class:`~.ros2.Ros2Transport` for ``version: 2``. Steps are paced at ``dt_s``
against the ROS clock — wall time, or ``/clock`` when ``use_sim_time`` is on — the same way on
both: step ``k`` of an episode starts ``k · dt_s`` after its step 0, and a step whose time has
already passed when the loop gets there is an **overrun**: it starts at once, the schedule
moves on from it (no burst of catch-up steps), and it is logged and counted
(:attr:`RosPlatform.overruns`).

Registered as ``ros`` (``platform=ros platform.version=2``) and ``ros1`` (ROS 1's settings
only); ``platform=ros2`` is ``conf/platform/ros2.yaml``, ``ros`` with ``version: 2``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, Optional

from oslkit.errors import ConfigError
from oslkit.interfaces import Platform

from .ros1 import Ros1Settings, Ros1Transport
from .ros2 import Reliability, Ros2Settings, Ros2Transport, check_ros2_settings
from .transport import ClockStalledError, Transport

__all__ = ["Ros1Platform", "Ros1PlatformConfig", "RosPlatform", "RosPlatformConfig",
           "ROS_VERSIONS"]

log = logging.getLogger(__name__)

#: the ROS versions the platform speaks
ROS_VERSIONS = (1, 2)


def _check_clock(config: Any) -> None:
    if config.clock_timeout_s <= 0:
        raise ConfigError(f"clock_timeout_s must be > 0, got {config.clock_timeout_s}")
    if config.overrun_margin_s < 0:
        raise ConfigError(f"overrun_margin_s must be >= 0, got {config.overrun_margin_s}")


@dataclass
class Ros1PlatformConfig(Ros1Settings):
    """The ROS 1 connection (see :class:`~.ros1.Ros1Settings`) and the clock's tolerances.

    Attributes:
        clock_timeout_s: how long (wall seconds) a simulated clock may stand still during a
            step's wait before the run stops (``/clock`` went quiet).
        overrun_margin_s: how late a step may start before it counts as an overrun.
    """

    clock_timeout_s: float = 5.0
    overrun_margin_s: float = 0.005

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_clock(self)


#: the settings only one ROS version has (the other rejects them when set)
_ROS1_ONLY = ("master_uri", "ros_ip")
_ROS2_ONLY = ("ros_domain_id", "localhost_only", "qos_depth", "qos_reliability",
              "best_effort_topics")


@dataclass
class RosPlatformConfig:
    """A ROS graph of either version, and the clock's tolerances.

    Attributes:
        version: 1 (ROS 1: rospy, a master) or 2 (ROS 2: rclpy, DDS discovery).
        node_name: this process's node name.
        anonymous: append a unique suffix to ``node_name``.
        use_sim_time: follow ``/clock``. ROS 1: None reads the master's ``/use_sim_time``
            (true/false must agree with it); ROS 2: this node's own parameter, None = off.
        connect_timeout_s: ROS 1: how long to wait for the master. ROS 2 has no master; the
            actuator's own ``connect_timeout_s`` bounds the wait for the base.
        clock_timeout_s: how long (wall seconds) ``/clock`` may stand still during a wait.
        overrun_margin_s: how late a step may start before it counts as an overrun.
        master_uri, ros_ip: ROS 1 only (see :class:`~.ros1.Ros1Settings`).
        ros_domain_id, localhost_only, qos_depth, qos_reliability, best_effort_topics: ROS 2
            only (see :class:`~.ros2.Ros2Settings`).
    """

    version: int = 1
    node_name: str = "oslkit"
    anonymous: bool = False
    use_sim_time: Optional[bool] = None
    connect_timeout_s: float = 5.0
    clock_timeout_s: float = 5.0
    overrun_margin_s: float = 0.005
    master_uri: Optional[str] = None
    ros_ip: Optional[str] = None
    ros_domain_id: Optional[int] = None
    localhost_only: Optional[bool] = None
    qos_depth: int = 10
    qos_reliability: Reliability = Reliability.reliable
    best_effort_topics: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if isinstance(self.version, bool) or self.version not in ROS_VERSIONS:
            raise ConfigError(f"platform.version must be 1 (ROS 1) or 2 (ROS 2), got "
                              f"{self.version!r}")
        _check_clock(self)
        check_ros2_settings(self)
        other = _ROS2_ONLY if self.version == 1 else _ROS1_ONLY
        for f in fields(self):
            if f.name not in other:
                continue
            default = f.default if f.default_factory is MISSING else f.default_factory()
            if getattr(self, f.name) != default:
                setting = f"platform.{f.name}"
                raise ConfigError(f"{setting} is a ROS {3 - self.version} setting, but "
                                  f"platform.version is {self.version}: set "
                                  f"platform.version={3 - self.version} (or "
                                  f"platform=ros{3 - self.version}), or leave {setting} out")
        self.transport_settings()  # the version's own checks

    def transport_settings(self) -> Ros1Settings | Ros2Settings:
        """The settings of this version's transport."""
        common = dict(node_name=self.node_name, anonymous=self.anonymous,
                      use_sim_time=self.use_sim_time, connect_timeout_s=self.connect_timeout_s)
        if self.version == 1:
            return Ros1Settings(master_uri=self.master_uri, ros_ip=self.ros_ip, **common)
        return Ros2Settings(ros_domain_id=self.ros_domain_id, localhost_only=self.localhost_only,
                            qos_depth=self.qos_depth, qos_reliability=self.qos_reliability,
                            best_effort_topics=list(self.best_effort_topics), **common)


class RosPlatform(Platform):
    """A ROS node for the run (ROS 1 or ROS 2), and steps paced at ``dt_s`` on its clock."""

    Config = RosPlatformConfig
    paced: ClassVar[bool] = True

    def __init__(self, config: Any, context: Any) -> None:
        super().__init__(config, context)
        self.dt_s = float(context.dt_s)
        #: 1 or 2
        self.version = int(getattr(config, "version", 1))
        self.label = f"ros{self.version}"
        self.by = f"platform={self.label}"
        self.transport: Transport = self._make_transport()
        #: steps that started later than their time (all episodes of the run)
        self.overruns = 0
        #: the overruns of the current episode
        self.episode_overruns = 0
        #: when the current step started on the ROS clock (its due time, or later if it overran):
        #: the actuator paces its control sub-steps from here, so they end when the next is due
        self.step_start_s = -math.inf
        self._origin = 0.0      # ROS time of the episode's step 0
        self._anchor = (0, 0.0)  # (step, ROS time) the schedule counts from
        self._started: dict[int, float] = {}  # time_s of the episode's steps that started

    def _make_transport(self) -> Transport:
        config = self.config
        if isinstance(config, Ros1Settings):  # Ros1PlatformConfig
            return Ros1Transport(config, by=self.by)
        settings = config.transport_settings()
        if self.version == 1:
            return Ros1Transport(settings, by=self.by)
        return Ros2Transport(settings, by=self.by)

    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """For contract checks: this process's own ``rosmaster`` on 127.0.0.1, wall clock
        (ROS 1, the default version: a test process runs one ROS, and the suite's is ROS 1;
        the ROS 2 platform's contract is checked in a process of its own by
        tests/turtlebot3/test_ros2_transport.py)."""
        from .master import shared_master

        return {"master_uri": shared_master().uri, "use_sim_time": False,
                "connect_timeout_s": 10.0}

    def now_s(self) -> float:
        """The ROS clock now (``/clock`` under use_sim_time, else wall time)."""
        return self.transport.now_s()

    def connect(self) -> None:
        self.transport.connect()

    def disconnect(self) -> None:
        if self.transport.connected and self.overruns:
            log.info("%s: %d step(s) overran dt_s=%g s in this run", self.label, self.overruns,
                     self.dt_s)
        self.transport.shutdown()

    def _wait_for_clock(self) -> None:
        """Wait for the first ``/clock`` (ROS time is 0 until then)."""
        try:
            self.transport.sleep_until(1e-9, stall_s=self.config.clock_timeout_s)
        except ClockStalledError:
            bag = "rosbag play --clock" if self.version == 1 else "ros2 bag play --clock"
            raise ClockStalledError(
                f"{self.by} has use_sim_time on, but no /clock message came within "
                f"{self.config.clock_timeout_s:g} s: start what publishes /clock (the simulation, "
                f"{bag}) or turn use_sim_time off") from None

    def time_s(self, step: int) -> float:
        """When step ``step`` started, on the ROS clock since the episode's step 0 (before
        the loop got there: when it is due, ``dt_s`` apart from the last step's schedule)."""
        if step in self._started:
            return self._started[step]
        anchor_step, anchor_t = self._anchor
        return anchor_t - self._origin + (step - anchor_step) * self.dt_s

    def wait_for_step(self, step: int) -> bool:
        """Block until step ``step``'s time on the ROS clock; step 0 starts an episode.
        True when the step started late (an overrun: the loop counts it per trial)."""
        transport = self.transport
        if step == 0:
            if transport.uses_sim_time and transport.now_s() == 0.0:
                self._wait_for_clock()
            self._origin = transport.now_s()
            self._anchor = (0, self._origin)
            self.episode_overruns = 0
            self._started = {0: 0.0}
            self.step_start_s = self._origin
            return False
        anchor_step, anchor_t = self._anchor
        due = anchor_t + (step - anchor_step) * self.dt_s
        now = transport.now_s()
        if now > due + self.config.overrun_margin_s:
            self.overruns += 1
            self.episode_overruns += 1
            (log.warning if self.episode_overruns == 1 else log.debug)(
                "%s: step %d started %.3f s late (dt_s=%g s); %d overrun(s) this episode",
                self.label, step, now - due, self.dt_s, self.episode_overruns)
            self._anchor = (step, now)
            late = True
        else:
            transport.sleep_until(due, stall_s=self.config.clock_timeout_s)
            now = max(due, transport.now_s())
            late = False
        self._started[step] = now - self._origin
        # the schedule's time, not when the wait returned: the actuator's sub-steps then end
        # when the next step is due, and the loop's own milliseconds do not add up step by step
        self.step_start_s = now if late else due
        return late


class Ros1Platform(RosPlatform):
    """``platform=ros1``: the ROS platform on ROS 1, with ROS 1's settings only."""

    Config = Ros1PlatformConfig
