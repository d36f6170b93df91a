"""The whole robot chain, end to end, as a user runs it (issue 11).

serial bytes → the robot-side node → ROS topics → oslkit's sensors → policy → ``/cmd_vel`` → the
simulated Turtlebot3 → ``/odom`` → the sensor rig → serial bytes, on a real rosmaster:

* a ``rosmaster --core`` of the run's own on a free port of 127.0.0.1 (a fresh one per run:
  ``/use_sim_time`` and the topics of one run never reach another, nor the session's master);
* ``sim_turtlebot.py --clock RATE``: the simulated base (unicycle kinematics within the Burger's
  limits, ``/odom`` at 30 Hz) publishing ``/clock`` at RATE × wall time; it reports every Twist
  it receives, which is what the tests assert about ``/cmd_vel``;
* two socat pty pairs and ``hardware/ros1/oslkit_sensor_node.py`` reading them (the robot-side
  node, on sim time through the master's ``/use_sim_time``);
* ``plume_rig.py``: the arena twin's filament plume and the simulated ``mq3``/``windsonic``
  models sampled at the base's true pose, written into the ptys as device frames;
* ``python -m oslkit +experiment=arena_moth +setup=turtlebot3 …`` in a subprocess, as a user
  runs it, with ``platform.use_sim_time=true``.

**ROS 2** (issue 11: "the same chain on ROS 2 with rclpy and discovery limited to localhost"):
the five-trial run is made on both ROS versions (``ros1``/``ros2`` in its tests' ids), and the
SIGTERM test too (``ros2-SIGTERM``, slow). On ROS 2 there is no master: every process (the base ``--ros 2``, the robot-side
node's ROS 2 front-end ``hardware/ros2/oslkit_sensor_node.py`` with ``use_sim_time:=true``, the
rig ``--ros 2``, oslkit with ``hardware.ros=2 platform.ros_domain_id=ID
platform.localhost_only=true``) joins a random domain of the run's own with discovery on
localhost only (the environment of ros2_fixtures.py); this process, which runs ROS 1, never
imports rclpy. Skipped, with the install command, where rclpy is not installed. ROS 2's chain
takes about half a core more than ROS 1's (each node's ``/clock`` subscription at 500 Hz).

The five-trial run is made once per ROS (``arena_run``) and looked at by two tests. The faults
run the same way on ROS 1: SIGTERM and Ctrl-C mid-trial, odometry that stops, the geofence, no
master, the operator's abort key, a serial port that closes, the master going away. About half
of the file (ROS 2's run, Ctrl-C next to SIGTERM, odometry that comes back, the abort key, the
master going away) is marked ``slow``: CI runs it after the default suite. Time runs at ``OSLKIT_E2E_CLOCK_RATE`` (default 20) × wall time;
``OSLKIT_E2E_LAG_WALL_S`` (0.5 s) is the wall-clock latency the chain's age limits allow for
(see ``LAG_WALL_S``; raise it on a loaded machine).
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import pytest

from ros2_fixtures import ros2_environ
from sensor_node_rig import SensorNodeProcess, wait_until
from serial_rig import TIMEOUT_S, PtyPair

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SIM = HERE / "sim_turtlebot.py"
RIG = HERE / "plume_rig.py"
NODE2 = REPO / "hardware" / "ros2" / "oslkit_sensor_node.py"
#: /clock's speed-up over wall time
RATE = float(os.environ.get("OSLKIT_E2E_CLOCK_RATE", "20"))
#: the wall-clock latency the chain may add (rig → pty → node → topic → oslkit; /odom) on a
#: loaded 2-core machine: 70 ms gaps were seen, and with the suite beside a CPU-heavy job a gas
#: reading 0.26 s late aborted a trial at 0.25. Every age limit is on the ROS clock, so at RATE×
#: the defaults (0.5 s: 25 ms of wall time at 20×) would trip on such a hiccup; the limits
#: below are the defaults or this latency in sim seconds, whichever is longer.
LAG_WALL_S = float(os.environ.get("OSLKIT_E2E_LAG_WALL_S", "0.5"))


def _sim_s(default_s: float) -> float:
    return max(default_s, LAG_WALL_S * RATE)


#: the actuator's pose watchdog and command timeout (default 0.5 s), in sim seconds
WATCHDOG_S = _sim_s(0.5)
#: the MQ-3's and the WindSonic's max_age_s (defaults 0.5 s and 1.5 s: a stale reading aborts
#: the trial), in sim seconds
GAS_AGE_S, WIND_AGE_S = _sim_s(0.5), _sim_s(1.5)
#: ROS 2: how long (wall seconds) oslkit waits for the first sensor messages and /clock, for
#: the seconds that DDS discovery may take (see ``Chain.ros_args``)
ROS2_STARTUP_S = 15.0
OUTCOMES = {"success", "timeout", "out_of_bounds", "aborted"}
ARENA = REPO / "hardware" / "arena.yaml"
S1 = (640.0, 0.0, 180.0)


def _stop(proc: Optional[subprocess.Popen], sig: int = signal.SIGTERM, timeout: float = 15) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(sig)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout)


class SimBase:
    """``sim_turtlebot.py --clock RATE`` and every Twist it received: (wall time, v, w, sim t)."""

    def __init__(self, env: dict[str, str], log: Any, ros: int = 1, rate: float = RATE) -> None:
        self.proc = subprocess.Popen([sys.executable, str(SIM), "--clock", str(rate), "--ros",
                                      str(ros)], env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=log, text=True, bufsize=1)
        self.twists: list[tuple[float, float, float, float]] = []
        self.events: list[dict] = []
        self.ready = threading.Event()
        self._cond = threading.Condition()
        threading.Thread(target=self._pump, daemon=True).start()
        if not self.ready.wait(30):
            _stop(self.proc)
            log.flush()
            raise AssertionError(f"the simulated base did not start: "
                                 f"{Path(log.name).read_text(errors='replace')[-2000:]}")

    def _pump(self) -> None:
        for line in self.proc.stdout:
            line = line.strip()
            if line == "READY":
                self.ready.set()
            elif line.startswith("{"):
                msg = json.loads(line)
                with self._cond:
                    if "v" in msg:
                        self.twists.append((time.monotonic(), msg["v"], msg["w"], msg["t"]))
                    else:
                        self.events.append(msg)
                    self._cond.notify_all()

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def snapshot(self) -> list[tuple[float, float, float, float]]:
        with self._cond:
            return list(self.twists)

    def wait_for(self, predicate: Callable[[list], bool], timeout_s: float, what: str) -> None:
        with self._cond:
            ok = self._cond.wait_for(lambda: predicate(self.twists), timeout_s)
        assert ok, f"timed out after {timeout_s:g} s waiting for {what}"

    def stop(self) -> None:
        _stop(self.proc)


def is_zero(twist: tuple[float, float, float, float]) -> bool:
    return twist[1] == 0.0 and twist[2] == 0.0


class Rig:
    """``plume_rig.py`` writing into the ptys; its samples (JSON lines) in ``log_path``."""

    def __init__(self, env: dict[str, str], mq3: PtyPair, windsonic: PtyPair,
                 start: tuple[float, float, float], log_path: Path, err: Any,
                 cache_dir: Path, ros: int = 1) -> None:
        self.log_path = log_path
        self.err_path = Path(err.name)
        self.proc = subprocess.Popen(
            [sys.executable, str(RIG), "--mq3", str(mq3.writer_path), "--windsonic",
             str(windsonic.writer_path), "--start", *(str(v) for v in start), "--log",
             str(log_path), "--ros", str(ros), *_rig_ros2_args(env, ros),
             f"cache_dir={cache_dir}"],
            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=err, text=True, bufsize=1)
        line = self.proc.stdout.readline().strip()  # READY, or "" when it died
        if line != "READY":
            _stop(self.proc)
            raise AssertionError(f"the plume rig did not start ({line!r}): "
                                 f"{self.err_path.read_text(errors='replace')[-3000:]}")

    def samples(self) -> list[dict]:
        with open(self.log_path, encoding="utf-8") as fh:
            return [json.loads(line) for line in fh if line.endswith("\n")]

    def stop(self) -> None:
        _stop(self.proc)


def _rig_ros2_args(env: dict[str, str], ros: int) -> list[str]:
    # the domain and the discovery range as arguments too (the environment says the same)
    return ["--domain-id", env["ROS_DOMAIN_ID"], "--localhost-only"] if ros == 2 else []


class Ros2SensorNode:
    """``hardware/ros2/oslkit_sensor_node.py`` (the robot-side node's ROS 2 front-end) with
    ``params`` as ROS 2 parameters, on the ROS clock (``use_sim_time``), in ``env``'s domain."""

    def __init__(self, env: dict[str, str], name: str, log_path: Path, **params: Any) -> None:
        args = ["--ros-args", "-r", f"__node:={name}"]
        for k, v in {**params, "use_sim_time": "true"}.items():
            args += ["-p", f"{k}:={v}"]
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen([sys.executable, str(NODE2), *args], env=env,
                                     stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")[-4000:]

    def stop(self) -> None:
        _stop(self.proc, timeout=TIMEOUT_S)  # SIGTERM: the node shuts down cleanly
        self._log.close()


class Chain:
    """The robot's side of the chain, running (master, base, ptys, node, rig), and oslkit's run
    on it, on ROS ``ros`` (2: no master, a domain of the run's own on localhost).
    ``make_pty(name)`` gives a socat pty pair (the ``pty_pair`` fixture's, or the module's)."""

    def __init__(self, folder: Path, env: dict[str, str], make_pty: Callable[[str], PtyPair],
                 start: tuple[float, float, float] = S1, deadman_timeout_s: float = 0.5,
                 ros: int = 1, rate: float = RATE) -> None:
        self.ros = ros
        self.rate = rate  # /clock's speed-up over wall time
        self.folder, self.cache_dir = folder, Path(env["OSLKIT_CACHE_DIR"])
        self.procs: list[Any] = []
        self._files: list[Any] = []
        self.oslkit: Optional[subprocess.Popen] = None
        self.run_dir = folder / "run"
        self.out_path, self.err_path = folder / "oslkit.out", folder / "oslkit.err"
        self.wall_s = math.nan
        self.base: Optional[SimBase] = None
        self.master: Any = None
        try:
            if ros == 2:
                self.env = ros2_environ(env, folder)
            else:
                from oslkit_plugins.turtlebot3.ros.master import LocalMaster

                self.master = LocalMaster(ros_home=folder / "ros").start()
                self.procs.append(self.master)
                self.env = self.master.env(env)
            self.env["PYTHONUNBUFFERED"] = "1"
            # the base first: with --clock it sets /use_sim_time (ROS 1), which the node reads
            # at start; ROS 2's node has its own use_sim_time parameter
            self.base = SimBase(self.env, self._log("base.log"), ros, rate)
            self.procs.append(self.base)
            mq3, windsonic = make_pty("mq3"), make_pty("windsonic")
            self.ptys = {"mq3": mq3, "windsonic": windsonic}
            params = dict(windsonic_port=windsonic.port, mq3_port=mq3.port,
                          deadman_timeout_s=deadman_timeout_s)
            if ros == 2:
                self.node = Ros2SensorNode(self.env, "oslkit_sensors", folder / "node.log",
                                           **params)
            else:
                self.node = SensorNodeProcess(self.master, "oslkit_sensors",
                                              folder / "node.log", **params)
            self.procs.append(self.node)
            self.rig = Rig(self.env, mq3, windsonic, start, folder / "rig.jsonl",
                           self._log("rig.err"), self.cache_dir, ros)
            self.procs.append(self.rig)
        except BaseException:
            self.close()
            raise

    def _log(self, name: str) -> Any:
        self._files.append(open(self.folder / name, "wb"))
        return self._files[-1]

    def ros_args(self) -> list[str]:
        """Where oslkit's node finds the others: the run's master (ROS 1), or ROS 2 and the
        run's domain on localhost."""
        if self.ros == 2:
            # DDS discovery (Fast DDS, localhost) often takes ~3 s of wall time to match a
            # publisher of another process; the first message's and the first /clock's waits
            # (5 s by default) get more, for a loaded machine
            startup = [f"sensors.{slot}.first_frame_timeout_s={ROS2_STARTUP_S}"
                       for slot in ("chemical", "anemometer")]
            return ["hardware.ros=2", f"platform.ros_domain_id={self.env['ROS_DOMAIN_ID']}",
                    "platform.localhost_only=true", f"platform.clock_timeout_s={ROS2_STARTUP_S}",
                    *startup]
        return [f"platform.master_uri={self.master.uri}"]

    def args(self, *overrides: str, trials: int = 5) -> list[str]:
        return ["+experiment=arena_moth", "+setup=turtlebot3", "hardware.prompt=false",
                "hardware.return_to_start=true", *self.ros_args(),
                "platform.use_sim_time=true", f"hydra.run.dir={self.run_dir}",
                f"cache_dir={self.cache_dir}", f"episode.trials={trials}",
                "output.progress=false", f"actuator.odom_max_age_s={WATCHDOG_S}",
                f"actuator.command_timeout_s={WATCHDOG_S}",
                f"sensors.chemical.max_age_s={GAS_AGE_S}",
                f"sensors.anemometer.max_age_s={WIND_AGE_S}",
                # a step is late by the loop's own few milliseconds, ×RATE in sim time
                f"platform.overrun_margin_s={_sim_s(0.005)}", *overrides]

    def start_oslkit(self, *overrides: str, trials: int = 5) -> subprocess.Popen:
        """``python -m oslkit …`` as a user starts it; signals go to it alone (as a terminal's
        Ctrl-C goes to its foreground job), stdin is a pipe (the operator's keys)."""
        self._t0 = time.monotonic()
        self.oslkit = subprocess.Popen(
            [sys.executable, "-m", "oslkit", *self.args(*overrides, trials=trials)],
            cwd=self.folder, env=self.env, stdin=subprocess.PIPE,
            stdout=self._log(self.out_path.name), stderr=self._log(self.err_path.name),
            preexec_fn=_default_sigint)
        return self.oslkit

    def wait_oslkit(self, timeout_s: float = 240) -> int:
        try:
            rc = self.oslkit.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.oslkit.kill()
            self.oslkit.wait()
            raise AssertionError(f"oslkit did not finish within {timeout_s:g} s:\n"
                                 f"{self.output()}") from None
        self.wall_s = time.monotonic() - self._t0
        return rc

    def output(self) -> str:
        """The run's console output and the end of its log (for failure messages)."""
        text = ""
        for path in (self.out_path, self.err_path):
            if path.exists():
                text += path.read_text(errors="replace")[-6000:]
        log = self.run_dir / "oslkit.log"
        if log.exists():
            text += "\n--- oslkit.log ---\n" + log.read_text(errors="replace")[-6000:]
        return text

    def trials(self) -> list[dict[str, str]]:
        path = self.run_dir / "trials.csv"
        if not path.exists():
            return []
        with open(path, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))

    def steps(self) -> list[dict[str, str]]:
        """steps.csv's decided steps (each trial's last row, where it ended, has no readings
        and no action: left out)."""
        with open(self.run_dir / "steps.csv", newline="", encoding="utf-8") as fh:
            return [s for s in csv.DictReader(fh) if s["action"] not in ("", "nan")]

    def sim_span_s(self) -> float:
        """Sim seconds from the first Twist the base received to the last."""
        twists = self.base.snapshot()
        return twists[-1][3] - twists[0][3] if twists else 0.0

    def check_alive(self) -> None:
        for name, proc in (("base", self.base.proc), ("rig", self.rig.proc),
                           ("node", self.node.proc)):
            assert proc.poll() is None, f"the {name} exited {proc.returncode}"

    def close(self) -> None:
        if self.oslkit is not None and self.oslkit.poll() is None:
            self.oslkit.kill()
            self.oslkit.wait()
        if getattr(self, "base", None) is not None:  # what reached /cmd_vel, for a post-mortem
            with open(self.folder / "cmd_vel.csv", "w", encoding="utf-8") as fh:
                fh.write("wall_s,v,w,sim_t\n")
                fh.writelines(",".join(map(str, t)) + "\n" for t in self.base.snapshot())
        for proc in reversed(self.procs):
            try:
                proc.stop()
            except Exception:  # teardown goes on: the others must stop too
                pass
        self.procs = []
        for fh in self._files:
            fh.close()


def _default_sigint() -> None:
    # a child of a shell job may inherit SIGINT ignored (then Ctrl-C never raises
    # KeyboardInterrupt); restore the default, as tests/conftest.py does
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _need_socat() -> None:
    if shutil.which("socat") is None:
        pytest.skip("socat is not installed: apt-get install socat (.ci/run does)")


#: the ROS versions of the parametrized chains (``ros1``, ``ros2`` in the test ids)
#: ROS 2's run is marked slow (the default suite keeps ROS 1's; CI runs both): ~25 s more
ROS_VERSIONS = [pytest.param(1, id="ros1"), pytest.param(2, id="ros2", marks=pytest.mark.slow)]


def _need_ros(request: pytest.FixtureRequest, ros: int) -> None:
    """Skips, with the install command, where that ROS is not installed."""
    request.getfixturevalue("ros2_installed" if ros == 2 else "ros1_installed")


@pytest.fixture
def chain(request, pty_pair, cli_environ, tmp_path) -> Iterator[Callable[..., Chain]]:
    """``chain(start=S1, deadman_timeout_s=0.5, rate=RATE)`` → the running robot side (stopped
    at the end), on ROS 1, or on the ROS that an indirect parameter names (1 or 2)."""
    ros = getattr(request, "param", 1)
    _need_ros(request, ros)
    _need_socat()
    made: list[Chain] = []

    def _make(start: tuple[float, float, float] = S1, deadman_timeout_s: float = 0.5,
              rate: float = RATE) -> Chain:
        made.append(Chain(tmp_path, cli_environ, pty_pair, start, deadman_timeout_s, ros, rate))
        return made[-1]

    yield _make
    for c in made:
        c.close()


# ----------------------------------------------------------------------------- the whole run
@pytest.fixture(scope="module", params=ROS_VERSIONS)
def arena_run(request, cache_dir, tmp_path_factory) -> Iterator[Chain]:
    """``+experiment=arena_moth +setup=turtlebot3``, five trials, over the whole chain: one
    run per ROS version, which the tests below look at from two sides."""
    ros = request.param
    _need_ros(request, ros)
    _need_socat()
    folder = tmp_path_factory.mktemp(f"arena-run-ros{ros}")
    env = dict(os.environ)  # as tests/conftest.py's cli_env: UTF-8, the test cache, no colour
    env.update(PYTHONIOENCODING="utf-8", OSLKIT_CACHE_DIR=str(cache_dir), NO_COLOR="1",
               PYTHONUNBUFFERED="1")
    pairs: list[PtyPair] = []

    def make_pty(name: str) -> PtyPair:
        pairs.append(PtyPair(folder, name))
        return pairs[-1]

    c = Chain(folder, env, make_pty, ros=ros)
    try:
        c.start_oslkit()
        c.rc = c.wait_oslkit()
        yield c
    finally:
        c.close()
        for pair in pairs:
            pair.close()


def test_arena_moth_runs_its_five_trials_through_the_whole_chain(arena_run):
    c = arena_run
    out = c.output()
    assert c.rc == 0, out
    trials = c.trials()
    outcomes = [t["outcome"] for t in trials]
    span = c.sim_span_s()
    print(f"\narena_moth over the chain on ROS {c.ros} at {RATE:g}x: {c.wall_s:.1f} s wall "
          f"for {span:.0f} s of sim time; outcomes {outcomes}; "
          f"{outcomes.count('success')}/{len(outcomes)} success")
    assert len(trials) == 5, out
    assert set(outcomes) <= OUTCOMES, outcomes
    # the moth rule finds the source in ~3 of 4 simulated arena trials (docs/arena.md)
    assert outcomes.count("success") >= 1, (outcomes, out)
    for t in trials:
        if t["outcome"] == "out_of_bounds":  # the geofence (hardware/arena.yaml), not a wall
            assert t["reason"].startswith("geofence: "), t
    for name in ("steps.csv", "summary.md", "trajectories.png"):
        assert (c.run_dir / name).is_file(), name
    # the real-time records: overruns counted per trial, decision latency per decided step
    assert all(int(t["overrun"]) >= 0 for t in trials)
    latency = [float(s["info.decision_latency_s"]) for s in c.steps()
               if s.get("info.decision_latency_s") not in (None, "", "nan")]
    assert latency and 0 <= min(latency) and max(latency) < 1.0, latency[:5]
    frames = c.run_dir / "frames"
    assert frames.is_dir()
    if frames.exists():  # the raw frames (docs/hardware.md, "Raw frames")
        for device in ("mq3", "windsonic"):
            path = frames / f"{device}.csv"
            with open(path, newline="", encoding="utf-8") as fh:
                rows = list(csv.DictReader(fh))
            assert len(rows) > 10, path
            # the node stamps on the sim clock too: a stamp is when the frame arrived, give or
            # take the chain's latency (a wall-clock stamp would be ~1.8e9 s away)
            late = [float(r["recv_time_s"]) - float(r["stamp_s"]) for r in rows]
            assert max(abs(v) for v in late) < GAS_AGE_S, (path, max(late), min(late))
    # sim time ran RATE x faster than the wall clock: the run took a fraction of its sim time
    assert c.wall_s < span / 3, (c.wall_s, span)
    # the readings came through the chain: every step read the MQ-3, the plume was seen, and
    # the wind was measured (NaN only when calm)
    steps = c.steps()
    concentration = [float(s["concentration"]) for s in steps]
    assert all(math.isfinite(v) for v in concentration)
    assert max(concentration) >= 10  # the arena's threshold (counts above the baseline)
    assert sum(math.isfinite(float(s["wind_u"])) for s in steps) > 0.9 * len(steps)
    # during the trials the robot stayed inside the geofence (the steps' poses are odometry's,
    # which on the simulated base is the truth): hardware/arena.yaml's 0.25 m, less 5 cm for
    # the last step's motion past its prediction (Twists and odometry arrive late)
    fence = 25.0 - 5.0
    for s in steps:
        assert fence <= float(s["x"]) <= 820 - fence and abs(float(s["y"])) <= 165 - fence, s
    # what reached /cmd_vel: moving commands, and a zero Twist at the end
    twists = c.base.snapshot()
    assert any(t[1] > 0.05 for t in twists)
    assert is_zero(twists[-1]), twists[-5:]


def test_the_robot_stays_inside_the_arena_between_trials_too(arena_run):
    """The rig's ground truth over the whole run, return drives included: inside the walls."""
    samples = arena_run.rig.samples()
    outside = [s for s in samples if not (0 <= s["x"] <= 820 and -165 <= s["y"] <= 165)]
    worst = max(outside, key=lambda s: max(abs(s["y"]) - 165, s["x"] - 820, -s["x"]),
                default=None)
    assert not outside, (f"{len(outside)} of {len(samples)} samples outside the arena's walls; "
                         f"the farthest: {worst}")


# ----------------------------------------------------------------------------- faults
def _decisions(c: Chain) -> list[dict]:
    path = c.run_dir / "decisions.jsonl"  # flushed every step: where the run is now
    if not path.exists():
        return []
    with open(path, encoding="utf-8") as fh:
        return [json.loads(line) for line in fh if line.endswith("\n")]


def _wait_mid_trial(c: Chain, trial: int, step: int, timeout_s: float = 120) -> None:
    """Until the run is at ``step`` of ``trial`` (its decisions), the processes alive."""
    def there() -> bool:
        assert c.oslkit.poll() is None, f"oslkit exited {c.oslkit.returncode}:\n{c.output()}"
        c.check_alive()
        return any(d["trial"] == trial and d["step"] >= step for d in _decisions(c))

    wait_until(there, f"step {step} of trial {trial}", timeout_s=timeout_s)


def _zero_after(c: Chain, wall_t: float, timeout_s: float) -> tuple[float, float, float, float]:
    """The first zero Twist the base received after ``wall_t``."""
    def zeros() -> list:
        return [t for t in c.base.snapshot() if t[0] > wall_t and is_zero(t)]

    wait_until(lambda: bool(zeros()), "a zero Twist", timeout_s=timeout_s)
    return zeros()[0]


@pytest.mark.parametrize("chain, sig, status", [
    # slow (~20 s each): a signal's way out is the default suite's in tests/test_cli_runs.py
    pytest.param(1, signal.SIGTERM, 143, id="SIGTERM", marks=pytest.mark.slow),
    pytest.param(1, signal.SIGINT, 130, id="Ctrl-C", marks=pytest.mark.slow),  # as SIGTERM
    pytest.param(2, signal.SIGTERM, 143, id="ros2-SIGTERM", marks=pytest.mark.slow)],
    indirect=["chain"])
def test_a_signal_mid_trial_stops_the_robot_and_keeps_the_finished_trials(chain, sig, status):
    # the node's dead-man far away: a zero Twist within the test's limit is oslkit's own
    c = chain(deadman_timeout_s=60.0)
    c.start_oslkit(trials=3)
    _wait_mid_trial(c, trial=2, step=3)
    sent = time.monotonic()
    c.oslkit.send_signal(sig)
    zero = _zero_after(c, sent, timeout_s=5.0)
    rc = c.wait_oslkit(timeout_s=60)
    print(f"\nROS {c.ros}, {signal.Signals(sig).name}: zero Twist {zero[0] - sent:.3f} s "
          f"(wall) after the signal; exit {rc}")
    assert rc == status, c.output()
    assert zero[0] - sent < 1.0
    # nothing moves the robot afterwards
    assert not [t for t in c.base.snapshot() if t[0] > zero[0] and not is_zero(t)]
    trials = c.trials()
    assert [t["trial"] for t in trials] == ["0", "1"], trials
    assert {t["outcome"] for t in trials} <= OUTCOMES - {"aborted"}
    assert (c.run_dir / "summary.md").is_file()  # of the finished trials


@pytest.mark.parametrize("comes_back", [pytest.param(True, id="odom-returns",
                                                     marks=pytest.mark.slow),
                                        pytest.param(False, id="odom-gone")])
def test_c_odometry_that_stops_aborts_the_trial_and_stops_the_robot(chain, comes_back):
    c = chain()
    c.start_oslkit("actuator.connect_timeout_s=3", trials=2)
    _wait_mid_trial(c, trial=0, step=5)
    last = c.base.snapshot()[-1]  # its sim time: about when the odometry stops
    c.base.send("odom off")
    zero = _zero_after(c, time.monotonic(), timeout_s=10.0)
    # within the watchdog's age (sim time), plus its polling (20 ms of wall time: 0.4 s of sim
    # time at 20x) and the machine's latencies (0.2 s of wall time allowed); without the
    # watchdog the trial would drive on blind for tens of seconds
    assert zero[3] - last[3] < WATCHDOG_S + max(1.0, 0.2 * RATE), (zero, last)
    wait_until(lambda: len(c.trials()) >= 1, "the aborted trial in trials.csv", timeout_s=30)
    if comes_back:
        c.base.send("odom on")
    rc = c.wait_oslkit(timeout_s=120)
    trials = c.trials()
    print(f"\nodometry stopped: zero Twist {zero[3] - last[3]:.2f} s (sim) after the last "
          f"command; trials {[(t['outcome'], t['reason']) for t in trials]}; exit {rc}")
    assert trials[0]["outcome"] == "aborted", trials
    assert "/odom" in trials[0]["reason"] and "old" in trials[0]["reason"], trials[0]
    if comes_back:  # the next reset waits for fresh odometry, and the run goes on
        assert rc == 0, c.output()
        assert len(trials) == 2 and trials[1]["outcome"] in OUTCOMES - {"aborted"}, trials
    else:  # the next reset's error stops the run (exit 3), the aborted trial kept
        assert rc == 3, c.output()
        assert len(trials) == 1
        assert "pose" in c.output() and "/odom" in c.output()
        # nothing moves the robot after the watchdog's zero: the fault is flagged and the zero
        # sent under the lock every drive command takes
        assert not [t for t in c.base.snapshot() if t[0] > zero[0] and not is_zero(t)]
    assert is_zero(c.base.snapshot()[-1])


@pytest.mark.slow  # the geofence veto itself is tested in the simulation (tests/test_abort.py)
def test_d_the_geofence_ends_the_trial_before_the_robot_crosses_its_margin(chain, tmp_path):
    # an arena of our own: one start 0.65 m from the +y wall, facing it, a 0.5 m margin
    from omegaconf import OmegaConf

    arena = OmegaConf.to_container(OmegaConf.load(ARENA))
    start = (640.0, 100.0, 90.0)
    arena.update(starts=[{"name": "W1", "position": list(start[:2])}],
                 start_heading_deg=start[2], geofence_margin_m=0.5)
    path = tmp_path / "arena_wall.yaml"
    path.write_text(OmegaConf.to_yaml(OmegaConf.create(arena)))
    fence_y = arena["y_max"] - 0.5 / arena["unit_m"]
    # time at 5× at most: the overshoot checked below is wall-clock stall × rate × speed, and one
    # 40 ms stall of a loaded CI machine at 20× (0.8 s of driving) was enough to fail it; the
    # run is two steps, so the lower rate costs under a second
    c = chain(start=start, rate=min(RATE, 5.0))
    c.start_oslkit(f"hardware.arena={path}", trials=1)
    rc = c.wait_oslkit()
    assert rc == 0, c.output()
    trials = c.trials()
    assert len(trials) == 1 and trials[0]["outcome"] == "out_of_bounds", trials
    assert trials[0]["reason"].startswith("geofence: "), trials[0]
    ys = [s["y"] for s in c.rig.samples()]
    print(f"\ngeofence: {trials[0]['reason']}; the robot's largest y {max(ys):.1f} (fence "
          f"{fence_y:g}) after {trials[0]['steps']} steps")
    assert int(trials[0]["steps"]) >= 1  # it drove before the fence stopped it
    # the fence judges each step by the actuator's prediction; after the step the base keeps
    # its last Twist until the next step's veto stops it — the loop's few milliseconds, × the
    # rate in sim time here (at 5×, 40 ms of wall time is 2 cm at 0.1 m/s): the margin absorbs
    # that; 2 cm past the fence would mean the fence let a step through
    assert max(ys) < fence_y + 2.0, (max(ys), fence_y)
    assert is_zero(c.base.snapshot()[-1])


def test_e_no_master_is_one_line_naming_where_to_set_it(ros1_installed, cli_environ, tmp_path):
    from oslkit.net import free_port

    uri = f"http://127.0.0.1:{free_port()}"
    proc = subprocess.run(
        [sys.executable, "-m", "oslkit", "+experiment=arena_moth", "+setup=turtlebot3",
         "hardware.prompt=false", f"platform.master_uri={uri}", "platform.connect_timeout_s=1",
         f"hydra.run.dir={tmp_path / 'run'}", f"cache_dir={cli_environ['OSLKIT_CACHE_DIR']}",
         "output.progress=false"],
        cwd=tmp_path, env=cli_environ, stdin=subprocess.DEVNULL, capture_output=True,
        text=True, timeout=120, preexec_fn=_default_sigint)
    said = proc.stdout + proc.stderr  # Hydra's console log goes to stdout
    assert proc.returncode == 2, said
    assert "Traceback" not in said, said
    errors = [line for line in said.splitlines() if "[ERROR]" in line or "error:" in line]
    assert len(errors) == 1, said
    assert uri in errors[0] and "ROS_MASTER_URI" in errors[0] and \
        "platform.master_uri" in errors[0], errors
    assert not (tmp_path / "run" / "trials.csv").exists()  # nothing ran, and none is named
    assert "trials.csv" not in said, said
    # the error is the last line printed, on stderr as every user error (issue 21): rospy's own
    # messages, its atexit hook's "signal_shutdown [atexit]" among them, are in the run's log
    # only (issue 20)
    printed = [line for line in proc.stderr.splitlines() if line.strip()]
    assert printed == errors and errors[0].startswith("oslkit: error: "), said
    assert "[rospy" not in said, said
    assert "signal_shutdown [atexit]" in (tmp_path / "run" / "oslkit.log").read_text()


@pytest.mark.slow
def test_f_the_operators_abort_key_ends_the_trial_and_the_run_goes_on(chain):
    """``a`` Enter on oslkit's standard input (hardware.operator_keys, on in the setup)."""
    c = chain()
    c.start_oslkit(trials=2)
    _wait_mid_trial(c, trial=0, step=3)
    pressed = time.monotonic()
    c.oslkit.stdin.write(b"a\n")
    c.oslkit.stdin.flush()
    zero = _zero_after(c, pressed, timeout_s=5.0)
    rc = c.wait_oslkit(timeout_s=120)
    trials = c.trials()
    assert rc == 0, c.output()
    assert trials[0]["outcome"] == "aborted", trials
    assert trials[0]["reason"] == "the operator aborted the trial (a, Enter)", trials[0]
    assert len(trials) == 2 and trials[1]["outcome"] != "aborted", trials
    assert zero[0] - pressed < 1.0
    summary = (c.run_dir / "summary.md").read_text()
    assert "| aborted |" in summary.splitlines()[0] + " |"  # counted, left out of the rates


@pytest.mark.slow  # a sensor that goes quiet: test_c (odometry) in the default suite
def test_g_a_serial_port_that_closes_stops_the_robot_and_the_run(chain):
    """The MQ-3's USB adapter unplugged mid-trial: the node loses the port, the gas topic goes
    quiet, the actuator's watchdog stops the robot and the trial ends aborted; the next trial
    waits for a fresh reading, which never comes: the run stops (exit 3), the trials kept."""
    c = chain()
    c.start_oslkit("sensors.chemical.first_frame_timeout_s=1", trials=2)
    _wait_mid_trial(c, trial=0, step=3)
    unplugged = time.monotonic()
    c.ptys["mq3"].close()
    zero = _zero_after(c, unplugged, timeout_s=10.0)
    rc = c.wait_oslkit(timeout_s=120)
    trials = c.trials()
    print(f"\nMQ-3 unplugged: zero Twist {zero[0] - unplugged:.3f} s (wall) later; "
          f"{[(t['outcome'], t['reason']) for t in trials]}; exit {rc}")
    assert trials[0]["outcome"] == "aborted", trials
    assert "went quiet" in trials[0]["reason"], trials[0]
    assert rc == 3, c.output()
    assert "no fresh reading" in c.output()
    assert zero[0] - unplugged < GAS_AGE_S / RATE + 1.0
    assert is_zero(c.base.snapshot()[-1])
    # rospy's connection chatter (the node dropping its publishers) is in the run's log, not on
    # the console (issue 20: it was 20 of the console's 30 lines)
    console = c.out_path.read_text(errors="replace") + c.err_path.read_text(errors="replace")
    chatter = [line for line in console.splitlines()
               if ("][rospy" in line or "][rosout" in line) and "[INFO]" in line]
    assert not chatter, console


@pytest.mark.slow
def test_h_the_master_going_away_mid_run_does_not_leave_the_robot_moving(chain):
    """ROS 1's nodes talk to each other directly once connected: with the master gone the run
    goes on over the links it has; what matters is that it ends with the robot stopped and the
    trials on disk, and that no traceback reaches the user."""
    c = chain()
    c.start_oslkit(trials=2)
    _wait_mid_trial(c, trial=0, step=3)
    c.master.stop()
    rc = c.wait_oslkit(timeout_s=120)
    trials = c.trials()
    print(f"\nmaster gone: {[(t['outcome'], t['reason']) for t in trials]}; exit {rc}")
    assert rc in (0, 3), c.output()
    assert "Traceback" not in c.err_path.read_text(errors="replace")
    assert len(trials) >= 1 and trials[0]["outcome"] in OUTCOMES
    assert is_zero(c.base.snapshot()[-1])
