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

Usage::

    python benchmarks/ros_latency.py                         # both modes, 600 steps each
    python benchmarks/ros_latency.py --frames locked --steps 1200 --out latency.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform as host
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
def frames_role() -> None:
    """``--role frames``: publish gas and wind frames when told (stdin), or at a rate.

    stdin: ``at T`` publishes one gas and one wind frame at wall time T; ``free HZ`` publishes
    at HZ on this process's own clock until ``stop``. stdout: ``READY``.
    """
    from oslkit_plugins.turtlebot3.ros import Ros1Settings, Ros1Transport

    transport = Ros1Transport(Ros1Settings(node_name="oslkit_bench_robot", use_sim_time=False),
                              by="the latency benchmark's frames")
    transport.connect()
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


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--role", choices=("bench", "frames"), default="bench",
                   help=argparse.SUPPRESS)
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


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.role == "frames":
        frames_role()
        return 0
    from oslkit_plugins.turtlebot3.ros.master import LocalMaster

    if args.nice:
        os.nice(args.nice)  # the master and the nodes started below inherit it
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
        nodes.append(Node([sys.executable, str(Path(__file__).resolve()), "--role", "frames"],
                          env, "the frames node"))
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
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    print(f"# ROS 1 command latency: policy={args.policy}, dt_s={args.dt_s:g}, "
          f"{host.python_implementation()} {host.python_version()}, {os.cpu_count()} CPUs"
          + (f", load average {load[0]:.2f}" if load else "")
          + (f", nice {args.nice:+d}" if args.nice else ""))
    for result in results:
        print()
        print(table(result))
    worst = max(r["figures"]["command_latency"].get("p99_ms", float("inf")) for r in results)
    print(f"\ncommand latency p99 (worst mode): {worst:.2f} ms; target < {TARGET_P99_MS:g} ms: "
          f"{'met' if worst < TARGET_P99_MS else 'MISSED'}")
    args.out.write_text(json.dumps({
        "benchmark": "ros_latency", "policy": args.policy, "dt_s": args.dt_s, "nice": args.nice,
        "python": host.python_version(), "cpus": os.cpu_count(),
        "load_average": list(load) if load else None, "target_p99_ms": TARGET_P99_MS,
        "results": results}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
