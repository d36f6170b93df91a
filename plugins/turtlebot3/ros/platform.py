"""The ``ros1`` platform: a run's connection to a ROS 1 graph and its clock.

It holds the :class:`~.ros1.Ros1Transport` that the robot's sensors and actuator reach through
their build context (``context.component("platform").transport``). Steps are paced at ``dt_s``
against the ROS clock — wall time, or ``/clock`` when ``use_sim_time`` is on: step ``k`` of an
episode starts ``k · dt_s`` after its step 0, and a step whose time has already passed when the
loop gets there is an **overrun**: it starts at once, the schedule moves on from it (no burst of
catch-up steps), and it is logged and counted (:attr:`Ros1Platform.overruns`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from oslkit.errors import ConfigError
from oslkit.interfaces import Platform

from .ros1 import Ros1Settings, Ros1Transport
from .transport import ClockStalledError

__all__ = ["Ros1Platform", "Ros1PlatformConfig"]

log = logging.getLogger(__name__)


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
        if self.clock_timeout_s <= 0:
            raise ConfigError(f"clock_timeout_s must be > 0, got {self.clock_timeout_s}")
        if self.overrun_margin_s < 0:
            raise ConfigError(f"overrun_margin_s must be >= 0, got {self.overrun_margin_s}")


class Ros1Platform(Platform):
    """A ROS 1 node for the run, and steps paced at ``dt_s`` on the ROS clock."""

    Config = Ros1PlatformConfig
    paced: ClassVar[bool] = True

    def __init__(self, config: Ros1PlatformConfig, context: Any) -> None:
        super().__init__(config, context)
        self.dt_s = float(context.dt_s)
        self.transport = Ros1Transport(config, by="platform=ros1")
        #: steps that started later than their time (all episodes of the run)
        self.overruns = 0
        #: the overruns of the current episode
        self.episode_overruns = 0
        self._origin = 0.0      # ROS time of the episode's step 0
        self._anchor = (0, 0.0)  # (step, ROS time) the schedule counts from
        self._started: dict[int, float] = {}  # time_s of the episode's steps that started

    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """For contract checks: this process's own ``rosmaster`` on 127.0.0.1, wall clock."""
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
            log.info("ros1: %d step(s) overran dt_s=%g s in this run", self.overruns, self.dt_s)
        self.transport.shutdown()

    def _wait_for_clock(self) -> None:
        """Wait for the first ``/clock`` (ROS time is 0 until then)."""
        try:
            self.transport.sleep_until(1e-9, stall_s=self.config.clock_timeout_s)
        except ClockStalledError:
            raise ClockStalledError(
                f"platform=ros1 has use_sim_time on, but no /clock message came within "
                f"{self.config.clock_timeout_s:g} s: start what publishes /clock (the simulation, "
                f"rosbag play --clock) or turn use_sim_time off") from None

    def time_s(self, step: int) -> float:
        """When step ``step`` started, on the ROS clock since the episode's step 0 (before
        the loop got there: when it is due, ``dt_s`` apart from the last step's schedule)."""
        if step in self._started:
            return self._started[step]
        anchor_step, anchor_t = self._anchor
        return anchor_t - self._origin + (step - anchor_step) * self.dt_s

    def wait_for_step(self, step: int) -> None:
        """Block until step ``step``'s time on the ROS clock; step 0 starts an episode."""
        transport = self.transport
        if step == 0:
            if transport.uses_sim_time and transport.now_s() == 0.0:
                self._wait_for_clock()
            self._origin = transport.now_s()
            self._anchor = (0, self._origin)
            self.episode_overruns = 0
            self._started = {0: 0.0}
            return
        anchor_step, anchor_t = self._anchor
        due = anchor_t + (step - anchor_step) * self.dt_s
        now = transport.now_s()
        if now > due + self.config.overrun_margin_s:
            self.overruns += 1
            self.episode_overruns += 1
            (log.warning if self.episode_overruns == 1 else log.debug)(
                "ros1: step %d started %.3f s late (dt_s=%g s); %d overrun(s) this episode",
                step, now - due, self.dt_s, self.episode_overruns)
            self._anchor = (step, now)
        else:
            transport.sleep_until(due, stall_s=self.config.clock_timeout_s)
            now = max(due, transport.now_s())
        self._started[step] = now - self._origin
