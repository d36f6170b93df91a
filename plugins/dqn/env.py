"""``VectorOSLEnv``: oslkit's public reinforcement-learning interface.

``n_envs`` episodes advance in lockstep on the components of a :class:`~oslkit.session.Session`
(its world, platform, sensors and actuator, its motion rule, its episode limits, success radius
and start ranges) through the same :class:`oslkit.stepper.Stepper` that ``python -m oslkit``
evaluates with — the agent's actions take the place of the policy's, and the
``override_command`` veto and the observers act on every step — so an agent trains on exactly
the environment that is evaluated, for any plume source. Finished episodes reset themselves (Gymnasium's vector-env convention, "next-step"
style: the row's returned observation is already the new episode's first one and the last one
of the ended episode is in ``info["final_obs"]``).

Actions are :data:`oslkit.types.COMPASS` ids: 0 left (−x), 1 down (−y), 2 right (+x), 3 up (+y);
the speed comes from the run's ``motion`` config (``motion.speed_rule=fixed``: a fixed step).
Rewards are paper Eq. 6 (:mod:`.reward`); observations are one of the layouts of
:mod:`.observation`.

Differences from an evaluation run, all deliberate:

* one lockstep clock drives the plume frames of every row (the sensors read one frame per
  step for the whole batch), so an auto-reset episode starts at whatever frame the clock is at,
  where an evaluation episode starts at frame 0. ``reset()`` starts every row at frame 0; later
  episodes see the frame cycle from a varying phase (a mild form of domain randomisation);
* sensors are reset (``Sensor.reset``) by ``reset()`` only, not per row;
* ``flip_augment=True`` shows a random half of the episodes the map mirrored across the
  x-axis — exactly the paper's flipped map: readings mirrored (y → −y, v → −v) and the actions
  up/down swapped — while the true plume stays the session's.

The hot path (``step``) has no per-environment Python loop: every quantity is an array over the
``n_envs`` rows.
"""

from __future__ import annotations

import logging
from typing import Any, Sequence

import numpy as np

from oslkit.config import StartMode
from oslkit.errors import ConfigError, TrialAborted
from oslkit.loop import REQUIRED_CHANNELS, EpisodeSpec
from oslkit.safety import fence_area
from oslkit.session import Session, check_start_positions
from oslkit.stepper import ContractError, Stepper
from oslkit.types import COMPASS, Observation, Outcome, RobotState

from .observation import LAYOUTS, ObservationBuilder, ObservationSpec
from .reward import RewardConfig, reward_eq6

__all__ = ["MIRRORED_ACTION", "OUTCOME_NAMES", "VectorOSLEnv"]

log = logging.getLogger("oslkit.dqn")

#: COMPASS action on the mirrored map → the same action on the true map (down ↔ up)
MIRRORED_ACTION = np.array([0, 3, 2, 1], dtype=np.int64)

#: info["outcome"] codes ("aborted": a safety monitor or a component ended the episode with
#: :class:`~oslkit.errors.TrialAborted`, for a reason other than leaving the map)
OUTCOME_NAMES = ("running", "success", "out_of_bounds", "timeout", "aborted")
RUNNING, SUCCESS, OUT_OF_BOUNDS, TIMEOUT, ABORTED = range(5)
#: TrialAborted's outcome → info["outcome"] code
_ABORT_CODES = {Outcome.OUT_OF_BOUNDS: OUT_OF_BOUNDS, Outcome.ABORTED: ABORTED,
                Outcome.TIMEOUT: TIMEOUT, Outcome.SUCCESS: SUCCESS}


class VectorOSLEnv:
    """n_envs episodes in lockstep on a Session's components, auto-resetting.

    Args:
        session: a Session (its plume source, sensors and actuator are built if needed; its
            policy is not used).
        n_envs: rows advanced per :meth:`step`.
        observation: ``"absolute"`` (the paper's (x, y, u, v, c)) or ``"egocentric"``.
        reward: the Eq. 6 constants (default: the paper's).
        seed: seeds the start positions and the flip draws (:meth:`reset` may reseed).
        flip_augment: show each episode the mirrored map with probability 1/2.
        wind_scale_mps: divides u and v in the observation.
        history: past concentrations in the egocentric layout.
        obs_spec: use this observation spec (e.g. a checkpoint's) instead of deriving one.

    Attributes:
        n_envs, obs_dim, n_actions (4), obs_low, obs_high ((obs_dim,) float32 bounds),
        spec (the ObservationSpec), area (the true map), episode (EpisodeSpec),
        env_steps (transitions produced since construction).
    """

    action_set = COMPASS

    def __init__(self, session: Session, n_envs: int, *, observation: str = "absolute",
                 reward: RewardConfig | None = None, seed: int = 0, flip_augment: bool = False,
                 wind_scale_mps: float = 1.0, history: int = 4,
                 obs_spec: ObservationSpec | None = None) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be ≥ 1; got {n_envs}")
        if observation not in LAYOUTS:
            raise ValueError(f"observation {observation!r} is unknown; choose one of: "
                             f"{', '.join(LAYOUTS)}")
        self.session = session
        self._owns_session = False
        self.n_envs = int(n_envs)
        self.reward_config = reward or RewardConfig()
        self.flip_augment = bool(flip_augment)
        run = session.run
        self.plume = session.build("plume_source")
        self.world = session.build("world")
        self.platform = session.build("platform")
        self.sensors = {key: session.build(f"sensors.{key}", "sensor", node)
                        for key, node in (session.cfg.get("sensors") or {}).items()}
        provided = {ch for s in self.sensors.values() for ch in type(s).channels}
        missing = [ch for ch in REQUIRED_CHANNELS if ch not in provided]
        if missing:
            raise ConfigError(f"sensors: no configured sensor provides {missing}")
        self.actuator = session.build("actuator")
        self.area = self.world.area
        self.start = session.start_config
        margin = run.episode.geofence_margin_m
        check_start_positions(self.start, self.area, margin)
        if self.flip_augment:
            self._check_mirrored_starts(margin)
        self.motion = run.motion
        ep = run.episode
        if ep.decision_period_steps not in (None, 1):
            # one env step is one decision; repeating actions in between (a frame skip) would
            # change the MDP the paper's DQN learns
            raise ConfigError(f"episode.decision_period_steps={ep.decision_period_steps}: the RL "
                              f"environment decides every step; use 1 for training and for "
                              f"evaluating a DQN")
        self.episode = EpisodeSpec.from_config(
            dt_s=run.dt_s, time_limit_s=ep.time_limit_s, success_radius_m=ep.success_radius_m,
            unit_m=self.area.unit_m, motion=run.motion, record_steps=False)
        # the loop's own step, with the agent deciding: the veto and observers apply here too
        self._stepper = Stepper(sensors=self.sensors, actuator=self.actuator, world=self.world,
                                platform=self.platform, spec=self.episode, hook=session.pm.hook)
        self._connected = False
        # the run's lifecycle, as in an evaluation run: the core geofence, the components that
        # observe, every plugin's on_run_start (a monitor arms itself there) and on_run_end
        components = {"plume_source": self.plume, "world": self.world, "platform": self.platform,
                      **{f"sensors.{k}": c for k, c in self.sensors.items()},
                      "actuator": self.actuator}
        self._lifecycle = session.run_lifecycle(components=components, mode="environment")
        a = self.area
        self.spec = obs_spec or ObservationSpec(
            layout=observation, x_min=a.x_min, x_max=a.x_max, y_min=a.y_min, y_max=a.y_max,
            concentration_scale=float(self.plume.concentration_scale),
            wind_scale_mps=wind_scale_mps, history=history, n_actions=COMPASS.n)
        self.obs_dim = self.spec.dim
        self.n_actions = COMPASS.n
        self.obs_low, self.obs_high = self.spec.bounds()
        self._builder = ObservationBuilder(self.spec, self.n_envs)
        self._ids = np.arange(self.n_envs)
        self._seed = int(seed)
        self._rng = np.random.default_rng(self._seed)
        self.env_steps = 0
        self._started = False

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_overrides(cls, overrides: Sequence[str], n_envs: int, **kw: Any) -> "VectorOSLEnv":
        """Compose a config from overrides (as the command line would), open a Session on it
        and build the env; :meth:`close` closes the session."""
        from oslkit import compose

        session = Session(compose(list(overrides)))
        try:
            env = cls(session, n_envs, **kw)
        except BaseException:
            session.close()
            raise
        env._owns_session = True
        return env

    def _check_mirrored_starts(self, geofence_margin_m: float | None) -> None:
        st, a = self.start, self.area
        if geofence_margin_m is not None:
            a = fence_area(a, float(geofence_margin_m))
        if st.mode == StartMode.fixed:
            pts = np.asarray(st.positions, float) * np.array([1.0, -1.0])
        else:
            pts = np.array([[st.x_range[0], -st.y_range[0]], [st.x_range[1], -st.y_range[1]]])
        if not a.contains(pts).all():
            where = "the map" if geofence_margin_m is None else "the geofence"
            raise ConfigError("flip_augment: the start positions mirrored across the x-axis "
                              f"leave {where} ({a.describe()}); use start ranges symmetric in y")

    # ------------------------------------------------------------------ episodes
    def _draw_starts(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(true start positions (n, 2), headings (n,), mirrored (n,)) of n new episodes."""
        st = self.start
        if st.mode == StartMode.fixed:
            pts = np.asarray(st.positions, float)
            xy = pts[self._rng.integers(len(pts), size=n)]
        else:
            xy = np.stack([self._rng.uniform(*st.x_range, size=n),
                           self._rng.uniform(*st.y_range, size=n)], axis=1)
        mirror = (self._rng.random(n) < 0.5) if self.flip_augment else np.zeros(n, bool)
        # drawn in the frame the agent sees; a mirrored episode's true start is mirrored back
        xy[:, 1] = np.where(mirror, -xy[:, 1], xy[:, 1])
        heading = np.full(n, np.deg2rad(st.heading_deg))
        heading = np.where(mirror, -heading, heading)
        return xy, heading, mirror

    def _observe(self, obs: Observation, rows: np.ndarray | slice,
                 mirror: np.ndarray) -> np.ndarray:
        if self.flip_augment and np.count_nonzero(mirror):
            # the agent's frame: positions mirrored before normalisation (see ObservationBuilder)
            pos = obs.position.copy()
            pos[:, 1] = np.where(mirror, -pos[:, 1], pos[:, 1])
            obs = Observation(obs.step, obs.time_s, obs.agent_ids, pos, obs.heading_rad,
                              obs.concentration, obs.concentration_norm, obs.wind_u, obs.wind_v,
                              obs.channels)
            return self._builder.build(obs, rows, mirror=mirror)
        return self._builder.build(obs, rows)

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start every row's episode at plume frame 0; returns the observations (n_envs, dim)."""
        if seed is not None:
            self._seed = int(seed)
            self._rng = np.random.default_rng(self._seed)
        n = self.n_envs
        if not self._connected:
            self.platform.connect()
            self._connected = True
            self._lifecycle.start()
        xy, heading, self._mirror = self._draw_starts(n)
        state = self._stepper.reset(xy, heading)  # sensors, then the actuator
        self._clock = 0
        self._t = np.zeros(n, np.int64)
        self._return = np.zeros(n, np.float64)
        self._hist = np.repeat(state.position[:, None, :], 4, axis=1)  # p_t, p_t-1, p_t-2, p_t-3
        self._builder.reset(n)
        self._last = self._stepper.sense(state, 0, self._ids)
        self._started = True
        return self._observe(self._last, slice(None), self._mirror)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                  dict[str, np.ndarray]]:
        """Advance every row one step with ``actions`` (n_envs,) COMPASS ids.

        Returns (obs (n, d) float32, reward (n,) float32, terminated (n,) bool (success or out
        of bounds), truncated (n,) bool (time limit), info). ``info`` holds arrays over all rows,
        meaningful where ``info["done"]``: ``final_obs`` (n, d) (rows that did not end hold
        their current observation), ``success``, ``episode_return``, ``episode_length``,
        ``outcome`` (codes into OUTCOME_NAMES), ``mirrored`` (the ended episode's map).
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions)
        if a.shape != (self.n_envs,) or a.dtype.kind not in "iu":
            raise ValueError(f"actions must be ({self.n_envs},) integers; got {a.shape} {a.dtype}")
        if self.n_envs and (a.min() < 0 or a.max() >= self.n_actions):
            raise ValueError(f"actions must be in 0…{self.n_actions - 1}; got {np.unique(a)}")
        a = a.astype(np.int64, copy=False)
        mirror = self._mirror
        true_a = np.where(mirror, MIRRORED_ACTION[a], a) if self.flip_augment else a
        old = self._hist[:, 0]
        success, inside, aborted = self._advance(true_a)
        new = self.actuator.state.position
        self._clock += 1
        self._t += 1
        obs = self._stepper.sense(self.actuator.state, self._clock, self._ids)

        # outcomes: success first, then leaving the map (or a monitor's abort); still inside
        # at the limit = timeout
        stopped = aborted != RUNNING
        terminated = success | ~inside | stopped
        truncated = ~terminated & (self._t >= self.episode.max_steps)
        step_vec = new - old
        failure = ~success & (~inside | truncated | stopped)
        reward = reward_eq6(self.reward_config, success=success, failure=failure,
                            back1=old, back4=self._hist[:, 3], has_history=self._t >= 4,
                            moved=np.hypot(step_vec[:, 0], step_vec[:, 1]),
                            c_norm=np.asarray(obs.concentration_norm, np.float64))
        self._return += reward
        hist = np.empty_like(self._hist)
        hist[:, 0], hist[:, 1:] = new, self._hist[:, :3]
        self._hist = hist
        self._builder.record_actions(slice(None), a)
        vec = self._observe(obs, slice(None), mirror)
        self._last = obs
        self.env_steps += self.n_envs

        done = terminated | truncated
        outcome = np.where(stopped, aborted, np.where(
            success, SUCCESS, np.where(~inside, OUT_OF_BOUNDS,
                                       np.where(truncated, TIMEOUT, RUNNING))))
        info: dict[str, np.ndarray] = {
            "done": done, "success": success, "outcome": outcome,
            "episode_return": self._return.copy(), "episode_length": self._t.copy(),
            "mirrored": mirror.copy(),
        }
        if np.count_nonzero(done):
            info["final_obs"] = vec.copy()
            self._reset_rows(np.flatnonzero(done), vec)
        else:
            info["final_obs"] = vec
        return vec, reward, terminated, truncated, info

    def _advance(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One stepper step of every row with ``actions`` (true-map COMPASS ids).

        A :class:`~oslkit.errors.TrialAborted` raised during the step (the core geofence, a
        plugin's monitor) ends the rows it names where they stand, as the evaluation loop does
        (:func:`oslkit.loop.run_batch`); the other rows repeat the step.

        Returns (success, inside, aborted), each (n_envs,): ``aborted`` holds the
        ``info["outcome"]`` code of the rows a monitor ended, RUNNING elsewhere.
        """
        n = self.n_envs
        aborted = np.full(n, RUNNING, np.int64)
        ids, obs, rows_actions = self._ids, self._last, actions
        success, inside = np.zeros(n, bool), np.ones(n, bool)
        while len(ids):
            try:
                out = self._stepper.step(self._clock, ids, obs=obs, actions=rows_actions,
                                         action_set=COMPASS)
            except TrialAborted as abort:
                named = ids if abort.agent_ids is None else np.asarray(abort.agent_ids,
                                                                       np.int64)
                if len(np.setdiff1d(named, ids)):
                    raise ContractError(f"TrialAborted named rows {named.tolist()}, not all of "
                                        f"which are active (active: {ids.tolist()})") from abort
                aborted[named] = _ABORT_CODES.get(abort.outcome, ABORTED)
                log.debug("rows %s ended at step %d: %s", named.tolist(), self._clock,
                          abort.reason)
                ids = ids[~np.isin(ids, named)]
                obs, rows_actions = self._last.select(ids), actions[ids]
                continue
            if len(ids) == n:  # no abort: the common case, without scattering
                return out.success, out.inside, aborted
            success[ids], inside[ids] = out.success, out.inside
            break
        return success, inside, aborted

    def _reset_rows(self, rows: np.ndarray, vec: np.ndarray) -> None:
        """Start new episodes in ``rows`` (at the current clock), writing their first
        observations into ``vec``."""
        xy, heading, mirror = self._draw_starts(len(rows))
        cur = self.actuator.state
        position, head = cur.position.copy(), cur.heading_rad.copy()
        position[rows], head[rows] = xy, heading
        state = self._stepper.place(position, head)
        self._mirror = self._mirror.copy()
        self._mirror[rows] = mirror
        self._t[rows] = 0
        self._return[rows] = 0.0
        self._hist[rows] = xy[:, None, :]
        sub = RobotState(state.position[rows], state.heading_rad[rows])
        fresh = self._stepper.sense(sub, self._clock, rows)
        self._builder.reset_rows(rows)
        vec[rows] = self._observe(fresh, rows, mirror)
        # the next command reads these rows' fresh observation
        last = self._last
        merged = {}
        for key in ("position", "heading_rad", "concentration", "concentration_norm", "wind_u",
                    "wind_v"):
            arr = np.array(getattr(last, key), copy=True)
            arr[rows] = getattr(fresh, key)
            merged[key] = arr
        self._last = Observation(step=last.step, time_s=last.time_s, agent_ids=last.agent_ids,
                                 channels=last.channels, **merged)

    @property
    def rng_state(self) -> dict:
        """The state of the generator of starts and flips (for checkpoints)."""
        return self._rng.bit_generator.state

    @rng_state.setter
    def rng_state(self, state: dict) -> None:
        self._rng.bit_generator.state = state

    def close(self) -> None:
        """Disconnect the platform, and close the session if this env opened it
        (:meth:`from_overrides`)."""
        if self._connected:
            try:
                self.actuator.stop()  # robots at rest before the connection goes
                self.platform.disconnect()
            finally:
                self._connected = False
                self._lifecycle.end()
        if self._owns_session:
            self.session.close()
            self._owns_session = False
