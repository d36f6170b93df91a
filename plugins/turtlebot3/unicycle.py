"""``unicycle``: a Turtlebot3-like differential-drive robot that turns at a finite rate.

The ``kinematic`` actuator (paper Eq. 5) turns instantly to the commanded heading φ. A real
Turtlebot3 is a unicycle: it gets a linear speed v and an angular speed ω (ROS ``cmd_vel``), and
the paper's robot turned at up to 0.3 rad/s. Per control step ``dt_s`` this actuator runs a
proportional heading controller, saturated at the maximum turn rate,

    e = wrap(φ − θ),   ω = sign(e) · min(k·|e|, ω_max, |e| / h),

integrated over ``substeps`` sub-steps of length h = dt_s / substeps, so that the robot moves on an
arc while it turns. Each sub-step is integrated exactly for its constant (v, ω):

    θ' = θ + ω h,   x' = x + v h cos(θ + ωh/2) · sinc(ωh/2),   y' = y + v h sin(θ + ωh/2) · sinc(ωh/2)

(the chord of the arc; with ω = 0 this is Eq. 5's straight step). The ``|e| / h`` cap stops the
controller from overshooting in a sub-step, whatever the gain, so the heading converges to φ
monotonically and the robot never turns more than ω_max·dt_s in a step.

Linear speed: the commanded speed, clipped to ``max_linear_speed_mps`` (Turtlebot3 Burger:
0.22 m/s). With ``turn_speed=cosine`` the linear speed is scaled by max(cos e, 0) in every
sub-step, so the robot slows down while its heading is far off and turns on the spot when the
error exceeds 90° (what many ROS controllers do); the default ``constant`` keeps the commanded
speed while turning, as a ``cmd_vel`` of (v, ω) does.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from oslkit.interfaces import Actuator
from oslkit.types import Command, RobotState

__all__ = ["TurnSpeed", "UnicycleActuator", "UnicycleConfig", "arc_step", "forward_speed",
           "heading_rate", "integrate_unicycle", "wrap_angle"]


class TurnSpeed(str, Enum):
    constant = "constant"  # v = commanded speed while turning
    cosine = "cosine"      # v = commanded speed · max(cos(heading error), 0)


@dataclass
class UnicycleConfig:
    """Turtlebot3-like limits (the paper: 0.3 rad/s) and the heading controller."""

    #: the largest turn rate ω_max (rad/s); the paper's robot turned at 0.3 rad/s
    max_angular_speed_radps: float = 0.3
    #: proportional gain k of the heading controller (1/s): ω = k · heading error, saturated
    heading_gain_per_s: float = 2.0
    #: the largest linear speed (m/s); Turtlebot3 Burger 0.22, Waffle 0.26
    max_linear_speed_mps: float = 0.22
    #: integration sub-steps per control step (the arc is followed in this many pieces)
    substeps: int = 10
    #: linear speed while turning: constant (the commanded one) or cosine (slowed by cos error)
    turn_speed: TurnSpeed = TurnSpeed.constant

    def __post_init__(self) -> None:
        if not self.max_angular_speed_radps > 0:
            raise ValueError(f"max_angular_speed_radps must be > 0 (the paper's robot: 0.3 rad/s); "
                             f"got {self.max_angular_speed_radps}")
        if not self.heading_gain_per_s > 0:
            raise ValueError(f"heading_gain_per_s must be > 0; got {self.heading_gain_per_s}")
        if not self.max_linear_speed_mps > 0:
            raise ValueError(f"max_linear_speed_mps must be > 0 (Turtlebot3 Burger: 0.22 m/s); "
                             f"got {self.max_linear_speed_mps}")
        if self.substeps < 1:
            raise ValueError(f"substeps must be ≥ 1; got {self.substeps}")


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped into [−π, π)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def heading_rate(err: np.ndarray, h: float, *, gain_per_s: float,
                 max_angular_speed_radps: float) -> np.ndarray:
    """The heading controller's turn rate ω (rad/s) for heading errors ``err`` (rad) over a
    sub-step of ``h`` s: ω = sign(e) · min(k·|e|, ω_max, |e| / h) (never overshoots in h)."""
    mag = np.minimum(np.minimum(gain_per_s * np.abs(err), max_angular_speed_radps),
                     np.abs(err) / h)
    return np.sign(err) * mag


def forward_speed(v: np.ndarray, err: np.ndarray, turn_speed: TurnSpeed) -> np.ndarray:
    """The linear speed while turning: ``v`` itself (``constant``), or v · max(cos e, 0)
    (``cosine``: slower while the heading is far off, on the spot beyond 90°)."""
    return v * np.maximum(np.cos(err), 0.0) if turn_speed == TurnSpeed.cosine else v


def arc_step(x: np.ndarray, y: np.ndarray, theta: np.ndarray, v: np.ndarray,
             omega: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, θ) after ``h`` s at constant (v, ω), integrated exactly (the chord of the arc);
    ``x``/``y`` are updated in place and returned."""
    half = 0.5 * omega * h
    chord = v * h * np.sinc(half / np.pi)  # np.sinc(x) = sin(πx)/(πx)
    mid = theta + half
    x += chord * np.cos(mid)
    y += chord * np.sin(mid)
    return x, y, theta + omega * h


def integrate_unicycle(xy: np.ndarray, theta: np.ndarray, phi: np.ndarray, speed_mps: np.ndarray,
                       config: UnicycleConfig, *, dt_s: float,
                       unit_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(new xy (n, 2), new heading (n,), last ω (n,)) after one control step of ``dt_s``:
    the heading controller toward ``phi`` in ``config.substeps`` sub-steps, positions in map
    units of ``unit_m`` m."""
    c = config
    h = dt_s / c.substeps
    v = np.clip(speed_mps, -c.max_linear_speed_mps, c.max_linear_speed_mps) / unit_m
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    theta = theta.copy()
    omega = np.zeros_like(theta)
    for _ in range(c.substeps):  # a fixed few sub-steps, each vectorised over robots
        err = wrap_angle(phi - theta)
        omega = heading_rate(err, h, gain_per_s=c.heading_gain_per_s,
                             max_angular_speed_radps=c.max_angular_speed_radps)
        x, y, theta = arc_step(x, y, theta, forward_speed(v, err, c.turn_speed), omega, h)
    return np.stack([x, y], axis=1), wrap_angle(theta), omega


class UnicycleActuator(Actuator):
    """A batch of unicycles: heading controlled toward the commanded φ at ≤ ω_max, moving on arcs."""

    Config = UnicycleConfig

    def __init__(self, config: UnicycleConfig, context) -> None:
        super().__init__(config, context)
        self.unit_m = context.world.area.unit_m
        self.dt_s = context.dt_s
        self._position = np.zeros((0, 2))
        self._heading = np.zeros(0)
        #: the turn rate (rad/s) of each robot at the end of its last step (for records, tests)
        self.angular_speed_radps = np.zeros(0)

    def reset(self, position: np.ndarray, heading_rad: np.ndarray) -> RobotState:
        self._position = np.array(position, dtype=np.float64)
        self._heading = wrap_angle(np.array(heading_rad, dtype=np.float64))
        self.angular_speed_radps = np.zeros(len(self._heading))
        return self.state

    def _integrate(self, xy: np.ndarray, theta: np.ndarray, phi: np.ndarray,
                   speed_mps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(new xy (n, 2), new heading (n,), last ω (n,)) after one control step."""
        return integrate_unicycle(xy, theta, phi, speed_mps, self.config, dt_s=self.dt_s,
                                  unit_m=self.unit_m)

    def apply(self, command: Command, agent_ids: np.ndarray) -> RobotState:
        # New arrays every step: observations and observers keep references to earlier states.
        agent_ids = np.asarray(agent_ids)
        n = len(agent_ids)
        phi = np.broadcast_to(np.asarray(command.heading_rad, dtype=np.float64), (n,))
        speed = np.broadcast_to(np.asarray(command.speed_mps, dtype=np.float64), (n,))
        position, heading = self._position.copy(), self._heading.copy()
        omega = np.zeros(len(heading))
        full = n == len(position)
        xy = position if full else position.take(agent_ids, axis=0)
        theta = heading if full else heading[agent_ids]
        new_xy, new_theta, w = self._integrate(xy, theta, phi, speed)
        if full:
            position, heading, omega = new_xy, new_theta, w
        else:
            position[agent_ids], heading[agent_ids], omega[agent_ids] = new_xy, new_theta, w
        self._position, self._heading, self.angular_speed_radps = position, heading, omega
        return RobotState(position, heading)

    @property
    def state(self) -> RobotState:
        return RobotState(self._position, self._heading)

    def predict(self, state: RobotState, command: Command, steps: int = 1) -> RobotState:
        """The arcs the robots would drive in ``steps`` steps, turning at ≤ ω_max."""
        n = len(state.heading_rad)
        phi = np.broadcast_to(np.asarray(command.heading_rad, dtype=np.float64), (n,))
        speed = np.broadcast_to(np.asarray(command.speed_mps, dtype=np.float64), (n,))
        xy, theta = np.asarray(state.position, dtype=np.float64), wrap_angle(state.heading_rad)
        for _ in range(steps):
            xy, theta, _ = self._integrate(xy, theta, phi, speed)
        return RobotState(xy, theta)
