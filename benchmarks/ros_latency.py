"""ROS command latency: a sensor frame published on the robot's side → its ``/cmd_vel`` command.

Over a real ROS 1 master, with the components a user runs: a :class:`oslkit.Session` in this
process with ``platform=ros1 sensor@sensors.chemical=mq3_ros
sensor@sensors.anemometer=windsonic_ros actuator=turtlebot3 policy=moth_alternate dt_s=0.1``
(10 Hz, one long trial on a large map), and two ROS nodes of their own (subprocesses):

* the robot's sensor frames: this script with ``--role frames`` publishes
  ``geometry_msgs/Vector3Stamped`` on ``/oslkit/gas`` and ``/oslkit/wind`` as the robot-side node
  does (header stamp = when the frame is published; the MQ-3's counts switch between in and out
  of the plume every 2 s, so the moth rule surges and casts);
* the base: ``tests/turtlebot3/sim_turtlebot.py`` (``/odom`` at 30 Hz), which reports when
  each Twist on ``/cmd_vel`` arrives.

Every time is this host's wall clock (ROS 1's wall time; all processes on one machine), per
step ``k``:

* ``t_pub``: the gas frame the step used was published (its header stamp); the frame used is the
  latest that had arrived when the step started sensing;
* ``t_arr``: it arrived in this process (a subscriber of the same topic in the sensor's node);
* ``t_sense``: the platform's wait for step ``k`` returned (``wait_for_step`` timed) and sensing
  began; ``t_decide0``/``t_decide1``: ``policy.decide`` began and ended (timed);
* ``t_cmd``: the step's Twist arrived at the base.

Reported: **command latency** = (t_arr − t_pub) + (t_cmd − t_sense), the time a frame spends in
transit and in oslkit, without the wait for the step's turn; that **wait** (t_sense − t_arr),
the phase between the sensor's frames and the loop's 10 Hz schedule, separately; the total
(t_cmd − t_pub); and the parts: transport in, sense (sensor reads, observe, encode, retrieve),
decide, act (command, veto, the actuator's first Twist and its trip to the base). Two ways of
sending frames (``--frames``):

* ``locked``: each frame is published ``--lead-ms`` (5 ms) before its step is due (the
  schedule is the platform's own, read after each step), so the wait is that lead, minus the
  transport, plus how late the step starts — the best case of a sensor in phase with the
  loop; a frame that comes after its step sensed (the frame process was held up) is counted,
  and that step is measured against the older frame it read;
* ``free``: frames at 10 Hz on the frame process's own clock, as the MQ-3 reader sends them: the
  wait is anywhere in [0, dt_s).

Both run by default (``--frames both``). The first ``--warmup-steps`` (20) steps are not
counted; how late each step started against the platform's schedule is reported too. The
figures are printed as a table and written as JSON (``--out``). This is a benchmark, not a
test: a loaded machine moves the tail. docs/ros.md (Latency) has measured figures.

**Veto → zero Twist** (``--measure veto``; issue 20: a geofence stop that reached the base
168 ms late on a busy machine): how long after a veto ends a trial does the base receive its
zero Twist? Per ROS version (``--veto-ros 1,2``, those installed), a subprocess of its own
(``--role veto``; a process runs one ROS) with its own simulated base, frames node and a ROS 1
master or a ROS 2 domain on localhost, runs the ``evaluate`` task — the recorders, the progress
and the run's log as a run has them — over ``+setup=turtlebot3``'s components on ``/clock`` at
``--clock`` (20) × wall time, as the end-to-end tests do. A veto of the benchmark's own
(:class:`TimedVeto`: the geofence's exception, on a schedule) ends every trial at step
``--veto-step`` (300: a 30 s trial, whose bookkeeping the loop does before its own stop) and
notes the wall time; the base notes when each Twist arrives (wall time). The figure is the time
from the veto to the first zero Twist after it, where the robot was moving. ``--load`` (the CPU
count) processes that burn a core each run meanwhile, started and stopped by the benchmark.
``--veto-compare both`` measures the actuator as it is (the veto path's stop) and, in the same
run, with its observer hooks taken off (``--baseline``: the loop's stop, as before issue 20).

Usage::

    python benchmarks/ros_latency.py                         # both, command: 600 steps a mode
    python benchmarks/ros_latency.py --measure command --frames locked --steps 1200
    python benchmarks/ros_latency.py --measure veto --veto-trials 60   # ROS 1 and 2, loaded
"""

from __future__ import annotations

import argparse
import json
import os
import platform as host
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from oslkit import hookimpl

REPO = Path(__file__).resolve().parents[1]
SIM_TURTLEBOT = REPO / "tests" / "turtlebot3" / "sim_turtlebot.py"
GAS_TOPIC, WIND_TOPIC = "/oslkit/gas", "/oslkit/wind"
TARGET_P99_MS = 20.0


# ---------------------------------------------------------------------------- the robot side
def robot_transport(ros: int, node_name: str, sim: bool = False) -> Any:
    """A connected transport of the robot side's nodes on ROS ``ros`` (the master or the
    domain and discovery range from the environment), on the wall clock or (``sim``) on
    ``/clock`` (ROS 1: as the master's ``/use_sim_time``, which the base sets)."""
    from oslkit_plugins.turtlebot3.ros import (Ros1Settings, Ros1Transport, Ros2Settings,
                                               Ros2Transport)

    by = "the latency benchmark's frames"
    transport = (Ros2Transport(Ros2Settings(node_name=node_name, use_sim_time=sim), by=by)
                 if ros == 2 else
                 Ros1Transport(Ros1Settings(node_name=node_name, use_sim_time=sim or None),
                               by=by))
    transport.connect()
    return transport


def frames_role(ros: int = 1, sim: bool = False) -> None:
    """``--role frames``: publish gas and wind frames when told (stdin), or at a rate.

    stdin: ``at T`` publishes one gas and one wind frame at wall time T; ``free HZ`` publishes
    at HZ of wall time until ``stop``. stdout: ``READY``. ``sim``: stamped on ``/clock``.
    """
    transport = robot_transport(ros, "oslkit_bench_robot", sim)
    Vector3Stamped = transport.message("geometry_msgs/Vector3Stamped")
    gas = transport.publisher(GAS_TOPIC, Vector3Stamped, queue_size=10)
    wind = transport.publisher(WIND_TOPIC, Vector3Stamped, queue_size=10)
    lock = threading.Lock()
    seq = [0]

    def publish() -> None:
        with lock:
            k = seq[0]
            seq[0] += 1
            # in the plume (150 counts, baseline 100) for 2 s, out of it for 2 s: surge, cast
            counts = 150.0 if (k // 20) % 2 == 0 else 100.0
            for pub, frame_id, x, y in ((gas, "mq3_link", counts, float(k % 65536)),
                                        (wind, "windsonic_link", -1.0, 0.3)):
                msg = Vector3Stamped()
                msg.header.stamp = transport.stamp()
                msg.header.frame_id = frame_id
                msg.vector.x, msg.vector.y, msg.vector.z = x, y, 0.0
                pub.publish(msg)

    free = threading.Event()
    period = [0.1]

    def free_run() -> None:
        next_t = time.time()
        while True:
            free.wait()
            now = time.time()
            if next_t < now - period[0]:
                next_t = now
            time.sleep(max(0.0, next_t - now))
            if free.is_set():
                publish()
            next_t += period[0]

    threading.Thread(target=free_run, daemon=True).start()
    print("READY", flush=True)
    for line in sys.stdin:
        words = line.split()
        if words[:1] == ["at"]:
            free.clear()
            delay = float(words[1]) - time.time()
            if delay > 0.002:
                time.sleep(delay - 0.002)
            while time.time() < float(words[1]):  # the last 2 ms: spin, for a precise phase
                pass
            publish()
        elif words[:1] == ["free"]:
            period[0] = 1.0 / float(words[1])
            free.set()
        elif words[:1] == ["stop"]:
            free.clear()


class Node:
    """A ROS node subprocess and its stdout lines (JSON parsed), read in a thread."""

    def __init__(self, argv: list[str], env: dict[str, str], name: str) -> None:
        self.name = name
        self.proc = subprocess.Popen(argv, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     bufsize=1)
        self.lines: list[dict] = []
        self.ready = threading.Event()
        self._lock = threading.Lock()
        threading.Thread(target=self._pump, daemon=True).start()
        if not self.ready.wait(60):
            self.stop()
            raise RuntimeError(f"{name} did not start: {self.proc.stderr.read()[-2000:]}")

    def _pump(self) -> None:
        for line in self.proc.stdout:
            line = line.strip()
            if line == "READY":
                self.ready.set()
            elif line.startswith("{"):
                with self._lock:
                    self.lines.append(json.loads(line))

    def snapshot(self) -> list[dict]:
        with self._lock:
            return list(self.lines)

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.communicate()


# ---------------------------------------------------------------------------- the PC side
@dataclass
class StepTimes:
    step: int
    #: when the platform's schedule has the step (s since the episode's step 0), before it
    scheduled_s: float = float("nan")
    t_sense: float = float("nan")
    t_decide0: float = float("nan")
    t_decide1: float = float("nan")


@dataclass
class Probe:
    """What this process records: every gas frame's arrival, every step's times."""

    frames: list[tuple[float, float]] = field(default_factory=list)  # (t_pub, t_arr)
    steps: list[StepTimes] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_gas(self, msg: Any) -> None:
        t_arr = time.time()
        with self.lock:
            self.frames.append((msg.header.stamp.to_sec(), t_arr))


class StepObserver:
    """The observer hooks (a plugin of the session's manager): this process's own subscriber
    of the gas topic for the run (on the platform's node, connected by ``on_run_start``), and
    one record per step."""

    def __init__(self, probe: Probe, platform: Any) -> None:
        self.probe, self.platform, self.transport = probe, platform, platform.transport
        self.subscription: Any = None

    @hookimpl
    def on_run_start(self, run: Any) -> None:
        self.subscription = self.transport.subscribe(GAS_TOPIC, "geometry_msgs/Vector3Stamped",
                                                     self.probe.on_gas)

    @hookimpl
    def on_step_start(self, step: int, state: Any, agent_ids: Any) -> None:
        self.probe.steps.append(StepTimes(step, self.platform.time_s(step)))

    @hookimpl
    def on_run_end(self, run: Any, results: Any, interrupted: bool) -> None:
        if self.subscription is not None:
            self.subscription.close()


def instrument(session: Any, probe: Probe, on_sense: Any) -> None:
    """Time the platform's wait (its return is when sensing starts) and the policy's decide."""
    pipeline = session.pipeline
    platform, policy = pipeline.platform, pipeline.policy
    wait, decide = platform.wait_for_step, policy.decide

    def timed_wait(step: int) -> None:
        wait(step)
        t = time.time()
        probe.steps[-1].t_sense = t
        on_sense(step, t)

    def timed_decide(*args: Any, **kwargs: Any) -> Any:
        record = probe.steps[-1]
        record.t_decide0 = time.time()
        try:
            return decide(*args, **kwargs)
        finally:
            record.t_decide1 = time.time()

    platform.wait_for_step = timed_wait
    policy.decide = timed_decide


def session_for(args: argparse.Namespace, master_uri: str, cache_dir: str) -> Any:
    from oslkit import Session, compose

    cfg = compose([
        f"cache_dir={cache_dir}", "output.progress=false",
        "platform=ros1", f"platform.master_uri={master_uri}", "platform.ros_ip=127.0.0.1",
        "platform.use_sim_time=false", "platform.node_name=oslkit_bench",
        "world=map", "plume_source=none", "world.x_min=-5000", "world.x_max=5000",
        "world.y_min=-5000", "world.y_max=5000", "world.source_x=4500", "world.source_y=4500",
        "sensor@sensors.chemical=mq3_ros", "sensor@sensors.anemometer=windsonic_ros",
        "sensors.anemometer.remove_robot_motion=false",
        "actuator=turtlebot3", f"policy={args.policy}", f"dt_s={args.dt_s}",
        "episode.trials=1", "episode.batch_size=1",
        f"episode.time_limit_s={(args.steps + args.warmup_steps) * args.dt_s}",
        "episode.start.mode=fixed", "episode.start.positions=[[0,0]]",
        *args.override,
    ])
    return Session(cfg)


def percentiles(values: list[float]) -> dict[str, float]:
    import numpy as np

    a = np.asarray(values, dtype=float) * 1000.0
    if not a.size:
        return {"n": 0}
    return {"n": int(a.size), "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max()),
            "mean_ms": float(a.mean())}


#: the figures, in the table's order
LABELS = {
    "command_latency": "command latency (transport in + in oslkit to the base)",
    "wait": "wait for the step (phase)",
    "total": "total: frame published → Twist at the base",
    "transport_in": "  transport in: published → arrived on the PC",
    "sense": "  sense: sensors, observe, encode, retrieve",
    "decide": "  decide: policy.decide",
    "act": "  act: command, veto, first Twist → the base",
    "in_oslkit_to_base": "  sensing started → Twist at the base",
    "late_start": "step started after its scheduled time",
}


def measure(args: argparse.Namespace, mode: str, master_uri: str, cache_dir: str,
            frames: Node, base: Node) -> dict[str, Any]:
    import bisect

    print(f"measuring: frames {mode}, {args.steps} steps at dt_s={args.dt_s} …", file=sys.stderr,
          flush=True)
    probe = Probe()
    frames.send(f"free {1.0 / args.dt_s:g}")  # a first frame for the sensors' reset
    session = session_for(args, master_uri, cache_dir)
    origin: list[float] = []

    def on_sense(step: int, t: float) -> None:
        if not origin:  # the episode's step 0, in wall time
            origin.append(t - session.pipeline.platform.time_s(step))
        if mode != "locked":
            return
        # the platform's schedule for the next step (it re-anchors after an overrun)
        due = origin[0] + session.pipeline.platform.time_s(step + 1)
        frames.send(f"at {due - args.lead_ms / 1000.0:.6f}")

    try:
        session.pm.register(StepObserver(probe, session.pipeline.platform))
        instrument(session, probe, on_sense)
        results = session.run_trials()
        overruns = session.pipeline.platform.overruns
    finally:
        frames.send("stop")
        session.close()
    time.sleep(0.5)  # the last Twists' lines
    twists = sorted(t["t"] for t in base.snapshot() if "v" in t)

    arrivals = sorted(probe.frames, key=lambda f: f[1])
    arr_times = [a for _, a in arrivals]
    rows = []
    steps = [s for s in probe.steps if s.step >= args.warmup_steps]
    for record, following in zip(steps, steps[1:] + [None]):
        i = bisect.bisect_right(arr_times, record.t_sense) - 1  # the frame the step read
        j = bisect.bisect_left(twists, record.t_sense)          # the step's Twist
        if i < 0 or j >= len(twists):
            continue
        t_pub, t_arr = arrivals[i]
        t_cmd = twists[j]
        if following is not None and t_cmd >= following.t_sense:
            continue  # no Twist of its own (cannot happen while every step drives)
        rows.append({
            "step": record.step,
            "command_latency": (t_arr - t_pub) + (t_cmd - record.t_sense),
            "wait": record.t_sense - t_arr,
            "total": t_cmd - t_pub,
            "transport_in": t_arr - t_pub,
            "sense": record.t_decide0 - record.t_sense,
            "decide": record.t_decide1 - record.t_decide0,
            "act": t_cmd - record.t_decide1,
            "in_oslkit_to_base": t_cmd - record.t_sense,
            "late_start": record.t_sense - (origin[0] + record.scheduled_s),
        })
    keys = tuple(LABELS)
    # locked: a step that read an older frame than its own (its frame came after it sensed)
    late = sum(r["wait"] > args.dt_s / 2 for r in rows) if mode == "locked" else None
    return {"frames": mode, "lead_ms": args.lead_ms if mode == "locked" else None,
            "steps_measured": len(rows), "steps_run": len(probe.steps),
            "frames_after_their_step": late,
            "trial_steps": results[0].steps if results else 0, "overruns": overruns,
            "figures": {k: percentiles([r[k] for r in rows]) for k in keys},
            "rows": rows if args.keep_rows else []}


def table(result: dict[str, Any]) -> str:
    lines = [f"frames {result['frames']}"
             + (f" (published {result['lead_ms']:g} ms before each step is due)"
                if result["lead_ms"] is not None else " (10 Hz on the robot's own clock)")
             + f": {result['steps_measured']} steps, {result['overruns']} overrun(s)"
             + (f", {result['frames_after_their_step']} frame(s) came after their step sensed"
                if result["lead_ms"] is not None else ""),
             f"{'ms':<58}{'p50':>8}{'p99':>8}{'max':>8}{'mean':>8}"]
    for key, label in LABELS.items():
        f = result["figures"][key]
        if f.get("n"):
            lines.append(f"{label:<58}{f['p50_ms']:>8.2f}{f['p99_ms']:>8.2f}"
                         f"{f['max_ms']:>8.2f}{f['mean_ms']:>8.2f}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- veto → zero Twist
#: the veto → zero Twist target (issue 20): p99 under load, wall time
VETO_TARGET_P99_MS = 20.0


class TimedVeto:
    """A veto of the benchmark's own (a plugin of the session's manager): at step ``step`` of
    every trial it raises what the geofence raises (:class:`~oslkit.errors.TrialAborted`,
    ``out_of_bounds``), noting the wall time just before. The geofence's own trigger depends on
    where the policy heads; this one fires on a schedule, through the same path."""

    def __init__(self, step: int) -> None:
        self.step = step
        self.times: list[float] = []

    @hookimpl
    def override_command(self, observation: Any, command: Any) -> None:
        from oslkit.errors import TrialAborted
        from oslkit.types import Outcome

        if observation.step != self.step:
            return None
        self.times.append(time.time())
        raise TrialAborted("geofence (the latency benchmark's): stopped",
                           outcome=Outcome.OUT_OF_BOUNDS)


def baseline_actuator() -> None:
    """``--baseline``: the ``turtlebot3`` actuator without its observer hooks, as before issue
    20 — the robot is stopped by the loop after the trial's bookkeeping and every
    ``on_episode_end`` observer (the recorders), not on the veto's path. For a comparison in
    the same run only."""
    from oslkit_plugins.turtlebot3.ros_actuator import Turtlebot3Actuator

    for name in ("override_command", "on_episode_start", "on_episode_end"):
        if name in vars(Turtlebot3Actuator):
            setattr(Turtlebot3Actuator, name, None)


def record_stops(sent: list[float]) -> None:
    """Note (wall time) each return of the actuator's ``stop_robots``: its zero Twists handed to
    the middleware (ROS 1: written to the socket, where it waits for that), which is oslkit's
    part of the way to the base; the rest is the middleware's and the base's."""
    from oslkit_plugins.turtlebot3.ros_actuator import Turtlebot3Actuator

    original = Turtlebot3Actuator.stop_robots

    def timed(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return original(self, *args, **kwargs)
        finally:
            sent.append(time.time())

    Turtlebot3Actuator.stop_robots = timed  # type: ignore[method-assign]


def veto_overrides(args: argparse.Namespace, run_dir: Path) -> list[str]:
    """The session of ``--role veto``: ``+setup=turtlebot3``'s components (ROS ``args.ros``,
    ``mq3_ros``/``windsonic_ros``, ``turtlebot3``) on a large map, on ``/clock`` at
    ``--clock`` × wall time (0: the wall clock)."""
    ros = (["platform=ros2", f"platform.ros_domain_id={os.environ['ROS_DOMAIN_ID']}",
            "platform.localhost_only=true"] if args.ros == 2 else
           ["platform=ros1", f"platform.master_uri={os.environ['ROS_MASTER_URI']}",
            "platform.ros_ip=127.0.0.1"])
    rate = max(1.0, args.clock_rate)
    # every age limit is on the ROS clock: at 20x the defaults (0.5 s) are 25 ms of wall time,
    # which a busy machine's hiccup trips (the end-to-end tests scale them the same way); the
    # command timeout so too, else the watchdog's own zero would stand in for the veto's
    lag_s = 0.5 * rate
    return [
        f"cache_dir={run_dir / 'cache'}", "output.progress=false", "output.plot=false",
        *ros, f"platform.use_sim_time={'true' if args.clock_rate else 'false'}",
        "platform.node_name=oslkit_bench",
        f"actuator.odom_max_age_s={lag_s:g}", f"actuator.command_timeout_s={lag_s:g}",
        f"sensors.chemical.max_age_s={lag_s:g}", f"sensors.anemometer.max_age_s={3 * lag_s:g}",
        "world=map", "plume_source=none", "world.x_min=-5000", "world.x_max=5000",
        "world.y_min=-5000", "world.y_max=5000", "world.source_x=4500", "world.source_y=4500",
        "sensor@sensors.chemical=mq3_ros", "sensor@sensors.anemometer=windsonic_ros",
        "sensors.anemometer.remove_robot_motion=false",
        # DDS discovery may take seconds on a loaded machine
        "sensors.chemical.first_frame_timeout_s=30", "sensors.anemometer.first_frame_timeout_s=30",
        "actuator=turtlebot3", "actuator.connect_timeout_s=30",
        f"policy={args.policy}", f"dt_s={args.dt_s}",
        f"episode.trials={args.veto_trials}", "episode.batch_size=1",
        f"episode.time_limit_s={(args.veto_step + 5) * args.dt_s}",
        "episode.start.mode=fixed", "episode.start.positions=[[0,0]]",
        *args.override,
    ]


def run_logging(run_dir: Path) -> None:
    """The handlers a Hydra run has (the console and the run's ``oslkit.log``, at INFO), so that
    the loop's logging costs what it costs in a run; the console is stderr here (stdout carries
    the result)."""
    import logging

    fmt = logging.Formatter("[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    root = logging.getLogger()
    for handler in (logging.StreamHandler(sys.stderr),
                    logging.FileHandler(run_dir / "oslkit.log", encoding="utf-8")):
        handler.setFormatter(fmt)
        root.addHandler(handler)
    root.setLevel(logging.INFO)


def veto_role(args: argparse.Namespace) -> None:
    """``--role veto``: one ROS (``--ros``), its own simulated base and frames node, and the
    ``evaluate`` task over a Session whose every trial the :class:`TimedVeto` ends; stdout: one
    JSON line, each veto's wall time, the Twists the base received (wall time, v, w) and when
    each stop handed its zero Twists over (:func:`record_stops`)."""
    from oslkit import Session, compose
    from oslkit_plugins.evaluate import EvaluateConfig, EvaluateTask

    if args.baseline:
        baseline_actuator()
    sent: list[float] = []
    record_stops(sent)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    run_dir = Path(tempfile.mkdtemp(prefix="oslkit-bench-veto-"))
    run_logging(run_dir)
    sim = ["--clock", f"{args.clock_rate:g}"]  # 0: the wall clock
    # the base first: on ROS 1 it sets the master's /use_sim_time, which the frames node reads
    nodes = [Node([sys.executable, str(SIM_TURTLEBOT), "--ros", str(args.ros), *sim], env,
                  "the simulated base"),
             Node([sys.executable, str(Path(__file__).resolve()), "--role", "frames", "--ros",
                   str(args.ros), *sim], env, "the frames node")]
    base, frames = nodes
    veto = TimedVeto(args.veto_step)
    try:
        # the sensors' rate on the ROS clock (dt_s), in frames per second of wall time
        frames.send(f"free {max(1.0, args.clock_rate) / args.dt_s:g}")
        with Session(compose(veto_overrides(args, run_dir)), run_dir=run_dir) as session:
            session.pm.register(veto)
            EvaluateTask(EvaluateConfig()).run(session)
        frames.send("stop")
        time.sleep(0.5)  # the last Twists' lines
    finally:
        for node in reversed(nodes):
            node.stop()
        shutil.rmtree(run_dir, ignore_errors=True)
    # on /clock the base's "t" is sim time: its arrival on the wall clock is "wall"
    twists = [(t.get("wall", t["t"]), t["v"], t["w"]) for t in base.snapshot() if "v" in t]
    print(json.dumps({"vetoes": veto.times, "twists": twists, "sent": sent}), flush=True)


def veto_latencies(vetoes: list[float], twists: list[tuple[float, float, float]],
                   sent: list[float]) -> tuple[list[float], list[float]]:
    """Per veto where the robot was moving (its last Twist before the veto was not zero), the
    wall time from the veto to the first zero Twist that reached the base after it, and to the
    first stop that handed one over after it (``sent``)."""
    import bisect

    twists = sorted(twists)
    times = [t for t, _, _ in twists]
    sent = sorted(sent)
    at_base, handed = [], []
    for t_veto in vetoes:
        i = bisect.bisect_right(times, t_veto)
        if i == 0 or (twists[i - 1][1] == 0.0 and twists[i - 1][2] == 0.0):
            continue  # standing: a zero Twist would say nothing
        zero = next((t for t, v, w in twists[i:] if v == 0.0 and w == 0.0), None)
        if zero is None:
            continue
        at_base.append(zero - t_veto)
        k = bisect.bisect_right(sent, t_veto)
        if k < len(sent):
            handed.append(sent[k] - t_veto)
    return at_base, handed


class CpuLoad:
    """``n`` processes that burn a core each (a busy machine), started and stopped by us."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> "CpuLoad":
        for _ in range(self.n):
            self.procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                               stdin=subprocess.DEVNULL))
        return self

    def __exit__(self, *exc: Any) -> None:
        for proc in self.procs:
            proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self.procs = []


def ros_available(ros: int) -> str | None:
    """Why ROS ``ros`` cannot be measured here, or None."""
    import importlib.util
    import shutil as sh

    if ros == 2:
        return None if importlib.util.find_spec("rclpy") else "rclpy is not installed"
    return None if sh.which("rosmaster") else "ROS 1 (rosmaster) is not installed"


def ros_env(ros: int, folder: Path) -> tuple[dict[str, str], Any]:
    """The environment of one ROS's processes (and the master we started, or None): ROS 1: a
    rosmaster of its own on 127.0.0.1; ROS 2: a random domain, discovery on localhost."""
    import random

    if ros == 1:
        from oslkit_plugins.turtlebot3.ros.master import LocalMaster

        master = LocalMaster().start()
        return dict(master.env(), ROS_IP="127.0.0.1", ROS_HOSTNAME="127.0.0.1"), master
    from oslkit_plugins.turtlebot3.ros.ros2 import discovery_environment

    env = dict(os.environ)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.update(discovery_environment(True, env), ROS_DOMAIN_ID=str(random.randint(102, 200)),
               ROS_LOG_DIR=str(folder / "ros-log"), ROS_HOME=str(folder / "ros-home"))
    return env, None


def measure_veto(args: argparse.Namespace, ros: int, baseline: bool) -> dict[str, Any]:
    """One ``--role veto`` run on ROS ``ros`` under ``--load`` burning processes."""
    what = "the loop's stop (before issue 20)" if baseline else "the veto path's stop"
    print(f"measuring: veto → zero Twist on ROS {ros}, {what}, {args.veto_trials} trials, "
          f"{args.load} CPU-burning process(es) …", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory(prefix="oslkit-bench-ros-") as folder:
        env, master = ros_env(ros, Path(folder))
        env.update(PYTHONUNBUFFERED="1", LITELLM_LOCAL_MODEL_COST_MAP="True")
        argv = [sys.executable, str(Path(__file__).resolve()), "--role", "veto", "--ros",
                str(ros), "--veto-trials", str(args.veto_trials), "--veto-step",
                str(args.veto_step), "--dt-s", str(args.dt_s), "--policy", args.policy,
                "--clock", f"{args.clock_rate:g}",
                *(["--baseline"] if baseline else []), *args.override]
        log_path = Path(folder) / "veto.log"
        try:
            with CpuLoad(args.load), open(log_path, "w") as log_file:
                proc = subprocess.run(argv, env=env, stdout=subprocess.PIPE, stderr=log_file,
                                      stdin=subprocess.DEVNULL, text=True, timeout=1800)
        finally:
            if master is not None:
                master.stop()
        if proc.returncode != 0 or not proc.stdout.strip():
            raise RuntimeError(f"the veto run on ROS {ros} failed ({proc.returncode}): "
                               f"{log_path.read_text(errors='replace')[-3000:]}")
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    at_base, handed = veto_latencies(data["vetoes"], [tuple(t) for t in data["twists"]],
                                     data.get("sent", []))
    return {"ros": ros, "baseline": baseline, "load": args.load, "vetoes": len(data["vetoes"]),
            "figures": percentiles(at_base), "handed_over": percentiles(handed)}


def veto_table(results: list[dict[str, Any]]) -> str:
    """The veto figures, and each ROS's baseline over fixed ratio where both were measured."""
    lines = [f"{'veto → zero Twist, ms':<44}{'':>5}{'at the base':^32}{'handed over':^16}",
             f"{'':<44}{'n':>5}{'p50':>8}{'p99':>8}{'max':>8}{'mean':>8}{'p50':>8}{'p99':>8}"]
    for r in results:
        f, h = r["figures"], r.get("handed_over", {})
        label = (f"ROS {r['ros']}, load {r['load']}: "
                 + ("the loop's stop (before)" if r["baseline"] else "the veto path (now)"))
        if f.get("n"):
            lines.append(f"{label:<44}{f['n']:>5}{f['p50_ms']:>8.2f}{f['p99_ms']:>8.2f}"
                         f"{f['max_ms']:>8.2f}{f['mean_ms']:>8.2f}"
                         + (f"{h['p50_ms']:>8.2f}{h['p99_ms']:>8.2f}" if h.get("n") else ""))
    for ros in sorted({r["ros"] for r in results}):
        pair = {r["baseline"]: r["figures"] for r in results if r["ros"] == ros}
        before, now = pair.get(True, {}), pair.get(False, {})
        if before.get("n") and now.get("n"):
            lines.append(f"ROS {ros}: before / now = p50 "
                         f"{before['p50_ms'] / now['p50_ms']:.1f}x, p99 "
                         f"{before['p99_ms'] / now['p99_ms']:.1f}x")
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--role", choices=("bench", "frames", "veto"), default="bench",
                   help=argparse.SUPPRESS)
    p.add_argument("--ros", type=int, choices=(1, 2), default=1, help=argparse.SUPPRESS)
    p.add_argument("--baseline", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--measure", choices=("command", "veto", "all"), default="all",
                   help="command latency (ROS 1), veto → zero Twist latency (ROS 1 and 2), or both")
    p.add_argument("--veto-ros", default="1,2",
                   help="veto: the ROS versions to measure (those installed)")
    p.add_argument("--veto-trials", type=int, default=100, help="veto: trials (one veto each)")
    p.add_argument("--veto-step", type=int, default=300,
                   help="veto: the step of each trial that the veto ends it at")
    p.add_argument("--veto-compare", choices=("now", "before", "both"), default="both",
                   help="veto: the veto path's stop (now), the loop's (before issue 20), or both")
    p.add_argument("--clock", dest="clock_rate", type=float, default=20.0,
                   help="veto: run on /clock at this many times wall time, as the end-to-end "
                        "tests do (0: the wall clock)")
    p.add_argument("--load", type=int, default=os.cpu_count() or 1,
                   help="veto: CPU-burning processes running while it measures (0: none)")
    p.add_argument("--frames", choices=("locked", "free", "both"), default="both",
                   help="when frames are published: just before each step is due, or at 10 Hz")
    p.add_argument("--steps", type=int, default=600, help="steps measured per mode")
    p.add_argument("--warmup-steps", type=int, default=20, help="steps not counted first")
    p.add_argument("--dt-s", type=float, default=0.1, help="the step (10 Hz)")
    p.add_argument("--lead-ms", type=float, default=5.0,
                   help="locked: how long before a step is due its frame is published")
    p.add_argument("--policy", default="moth_alternate", help="policy option")
    p.add_argument("--master-uri", default=None,
                   help="an existing master (default: a rosmaster of its own on 127.0.0.1)")
    p.add_argument("--out", type=Path, default=Path("ros_latency.json"), help="the JSON figures")
    p.add_argument("--keep-rows", action="store_true", help="every step's times in the JSON")
    p.add_argument("--nice", type=int, default=0,
                   help="add this to the scheduling priority of this process and the nodes it "
                        "starts (negative: ahead of other work on a shared machine; needs root)")
    p.add_argument("override", nargs="*", help="more config overrides for the session")
    return p.parse_args(argv)


def measure_commands(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The command latency over ROS 1 in this process (``--frames``' modes)."""
    from oslkit_plugins.turtlebot3.ros.master import LocalMaster

    master = None if args.master_uri else LocalMaster().start()
    uri = args.master_uri or master.uri
    env = master.env() if master else dict(os.environ, ROS_MASTER_URI=uri)
    env.update(PYTHONUNBUFFERED="1", LITELLM_LOCAL_MODEL_COST_MAP="True")
    os.environ.update(ROS_IP=env.get("ROS_IP", "127.0.0.1"),
                      ROS_HOSTNAME=env.get("ROS_HOSTNAME", "127.0.0.1"))
    if master:
        os.environ["ROS_HOME"] = str(master.ros_home)
    nodes: list[Node] = []
    results = []
    try:
        nodes.append(Node([sys.executable, str(Path(__file__).resolve()), "--role", "frames",
                           "--clock", "0"], env, "the frames node"))
        nodes.append(Node([sys.executable, str(SIM_TURTLEBOT)], env, "the simulated base"))
        frames, base = nodes
        modes = ["locked", "free"] if args.frames == "both" else [args.frames]
        with tempfile.TemporaryDirectory(prefix="oslkit-bench-") as cache_dir:
            for mode in modes:
                results.append(measure(args, mode, uri, cache_dir, frames, base))
    finally:
        for node in reversed(nodes):
            node.stop()
        if master:
            master.stop()
    return results


def measure_vetoes(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The veto → zero Twist latency on each ROS asked for and installed."""
    results = []
    compare = {"now": [False], "before": [True], "both": [True, False]}[args.veto_compare]
    for ros in (int(v) for v in args.veto_ros.split(",") if v.strip()):
        missing = ros_available(ros)
        if missing:
            print(f"veto on ROS {ros}: skipped, {missing}", file=sys.stderr)
            continue
        for baseline in compare:
            results.append(measure_veto(args, ros, baseline))
    return results


def header(args: argparse.Namespace) -> str:
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return (f"{host.python_implementation()} {host.python_version()}, {os.cpu_count()} CPUs"
            + (f", load average {load[0]:.2f}" if load else "")
            + (f", nice {args.nice:+d}" if args.nice else ""))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.role == "frames":
        frames_role(args.ros, bool(args.clock_rate))
        return 0
    if args.role == "veto":
        veto_role(args)
        return 0
    if args.nice:
        os.nice(args.nice)  # the master and the nodes started below inherit it
    commands = measure_commands(args) if args.measure in ("command", "all") else []
    vetoes = measure_vetoes(args) if args.measure in ("veto", "all") else []
    if commands:
        print(f"# ROS 1 command latency: policy={args.policy}, dt_s={args.dt_s:g}, "
              + header(args))
        for result in commands:
            print()
            print(table(result))
        worst = max(r["figures"]["command_latency"].get("p99_ms", float("inf"))
                    for r in commands)
        print(f"\ncommand latency p99 (worst mode): {worst:.2f} ms; target < "
              f"{TARGET_P99_MS:g} ms: {'met' if worst < TARGET_P99_MS else 'MISSED'}")
    if vetoes:
        print(f"\n# veto → zero Twist: policy={args.policy}, dt_s={args.dt_s:g}, veto at step "
              f"{args.veto_step} of each trial, {args.load} CPU-burning process(es), "
              + header(args))
        print(veto_table(vetoes))
        now = [r["figures"].get("p99_ms", float("inf")) for r in vetoes if not r["baseline"]]
        if now:
            print(f"veto → zero Twist p99 (worst ROS): {max(now):.2f} ms; target <= "
                  f"{VETO_TARGET_P99_MS:g} ms: "
                  f"{'met' if max(now) <= VETO_TARGET_P99_MS else 'MISSED'}")
    args.out.write_text(json.dumps({
        "benchmark": "ros_latency", "policy": args.policy, "dt_s": args.dt_s, "nice": args.nice,
        "python": host.python_version(), "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "target_p99_ms": TARGET_P99_MS, "results": commands,
        "veto_target_p99_ms": VETO_TARGET_P99_MS, "veto_results": vetoes}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
