"""The sweep-wide LLM request limits (plugins/llm/limits.py) across real processes.

Several interpreters, each with its own litellm backend, call one OpenAI-compatible stub server
on 127.0.0.1 at the same moment (the jobs of a sweep). The server counts the requests it is
answering at once and answers every 5th with HTTP 429 and a Retry-After; the limits must hold
across the processes, every 429 must be retried with back-off, and after a 429 no process may
start a request until the pause is over.
"""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from stub_openai import Behaviour

from oslkit.types import ChatRequest
from oslkit_plugins.llm import limits as limits_module
from oslkit_plugins.llm.calls import CallConfig
from oslkit_plugins.llm.limits import WINDOW_S, SharedLimiter
from oslkit_plugins.llm.litellm_backend import LiteLLMBackend

WORKER = r"""
import json, sys
import numpy as np
from oslkit.interfaces import BuildContext
from oslkit.types import ChatRequest
from oslkit_plugins.llm import limits
from oslkit_plugins.llm.litellm_backend import LiteLLMBackend

# this process's budget decisions on the shared (wall) clock: each start let through, and each
# pause recorded after a 429 (when it was written, and until when it holds)
events = []
_try_start, _pause = limits.SharedLimiter._try_start, limits.SharedLimiter.pause

def try_start(self):
    wait = _try_start(self)
    if wait == 0:
        events.append(["start", limits._now()])
    return wait

def pause(self, seconds):
    t = limits._now()
    _pause(self, seconds)
    events.append(["pause", limits._now(), t + seconds])

limits.SharedLimiter._try_start, limits.SharedLimiter.pause = try_start, pause

cfg = json.loads(sys.argv[1])
ctx = BuildContext(slot="llm_backend", rng=np.random.default_rng(0), cache_dir=cfg.pop("cache_dir"))
n, tag = cfg.pop("n"), cfg.pop("tag")
backend = LiteLLMBackend(LiteLLMBackend.Config(**cfg), ctx)
print("ready", flush=True)
sys.stdin.readline()  # all processes start together
out = backend.complete([ChatRequest([{"role": "user", "content": f"{tag}: request {i}"}])
                        for i in range(n)])
backend.close()
print(json.dumps({"errors": [c.error for c in out], "texts": [c.text for c in out],
                  "calls": backend.calls, "events": events}), flush=True)
"""


def run_jobs(n_procs: int, config: dict, tmp_path: Path, timeout: float = 240) -> list[dict]:
    """Start ``n_procs`` interpreters with ``config``, release them at once, return their
    reports."""
    env = dict(os.environ, PYTHONIOENCODING="utf-8", LITELLM_LOCAL_MODEL_COST_MAP="True")
    procs = []
    try:
        for i in range(n_procs):
            cfg = dict(config, tag=f"job {i}", cache_dir=str(tmp_path / "cache"))
            procs.append(subprocess.Popen([sys.executable, "-c", WORKER, json.dumps(cfg)],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True, env=env))
        for p in procs:
            line = p.stdout.readline()
            assert line.strip() == "ready", (line, p.stderr.read() if p.poll() is not None else "")
        for p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
        reports = []
        for p in procs:
            out, err = p.communicate(timeout=timeout)
            assert p.returncode == 0, err[-3000:]
            reports.append(json.loads(out.strip().splitlines()[-1]))
        return reports
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)


def test_concurrent_processes_share_the_in_flight_limit_and_pause_after_a_429(stub, tmp_path):
    stub.behaviour = Behaviour(text="Response to user:#### 1", delay_s=0.3, status=429,
                               fail_every=5, retry_after="1")
    config = dict(model="openai/stub", api_base=stub.api_base, cache=False, concurrency=10,
                  sweep_concurrency=2, max_retries=4, backoff_s=0.2, max_backoff_s=5.0)
    reports = run_jobs(3, dict(config, n=6), tmp_path)

    # every request succeeded in the end: the 429s were retried
    assert all(e is None for r in reports for e in r["errors"]), reports
    assert all(t == "Response to user:#### 1" for r in reports for t in r["texts"])
    statuses = [s for _, s in stub.log]
    assert statuses.count(429) >= 3 and statuses.count(200) == 18
    assert sum(r["calls"] for r in reports) == len(stub.log)
    # never more than 2 requests in flight across the 3 processes (each allows 10 of its own)
    assert stub.peak_in_flight <= 2, stub.peak_in_flight
    # after a 429 the sweep holds off for the Retry-After (1 s): once the pause is written, no
    # process lets a request start until it is over. Checked on the processes' own clock, where
    # the limiter decides: at the server a request let through just before the pause was written
    # may still arrive after it (the client's send path takes up to ~0.3 s on a loaded CI
    # machine), which is no breach of the limit
    events = [e for r in reports for e in r["events"]]
    pauses = [(written, until) for what, written, *rest in events if what == "pause"
              for until in rest]
    starts = [t for what, t, *_ in events if what == "start"]
    assert len(pauses) == statuses.count(429)
    assert all(until - written > 0.9 for written, until in pauses), pauses  # the Retry-After
    for written, until in pauses:
        # 0.05 s: a start decided just before the pause was written, logged a moment later
        inside = [round(t - written, 3) for t in starts if written + 0.05 < t < until]
        assert not inside, f"requests started {inside} s into a pause of {until - written:.2f} s"
    # the limits live under the run's cache folder, per model and server
    folders = list((tmp_path / "cache" / "llm_limits").iterdir())
    assert len(folders) == 1 and folders[0].name.startswith("openai_stub-")
    assert len(list(folders[0].glob("slot-*.lock"))) == 2


def test_a_429_pauses_the_sweep_before_its_request_gives_up_its_slot(make_backend, stub,
                                                                      monkeypatch):
    """The pause must be in the shared file before the slot is free: a job waiting for that
    slot (polling every 50 ms) would otherwise start its request inside the pause."""
    stub.behaviour = Behaviour(text="Response to user:#### 0", status=429, fail_times=1,
                               retry_after="0.2")
    backend = make_backend(LiteLLMBackend, model="openai/stub", api_base=stub.api_base,
                           cache=False, sweep_concurrency=1, max_retries=2, backoff_s=0.05)
    slot_held_at_pause = []
    real_pause = SharedLimiter.pause

    def pause(self, seconds):
        fd = os.open(self.folder / "slot-0.lock", os.O_RDWR)
        try:  # another process's attempt at the only slot
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            slot_held_at_pause.append(False)
            fcntl.flock(fd, fcntl.LOCK_UN)
        except BlockingIOError:
            slot_held_at_pause.append(True)
        finally:
            os.close(fd)
        real_pause(self, seconds)

    monkeypatch.setattr(SharedLimiter, "pause", pause)
    out = backend.complete([ChatRequest([{"role": "user", "content": "say 0"}])])
    assert out[0].error is None and [s for _, s in stub.log] == [429, 200]
    assert slot_held_at_pause == [True]


def test_without_a_shared_limit_the_stub_sees_the_requests_at_once(make_backend, stub):
    """The control: the server's count of requests in flight is real."""
    stub.behaviour = Behaviour(text="Response to user:#### 0", delay_s=0.5)
    backend = make_backend(LiteLLMBackend, model="openai/stub", api_base=stub.api_base,
                           cache=False, concurrency=10)
    out = backend.complete([ChatRequest([{"role": "user", "content": f"say {i}"}])
                            for i in range(6)])
    assert [c.error for c in out] == [None] * 6
    assert stub.peak_in_flight >= 4


@pytest.mark.slow
def test_requests_per_minute_hold_across_processes(stub, tmp_path):
    """3 processes, 2 requests each, 4 per minute for the sweep: 4 start at once, the other 2
    wait for the window (a real minute: slow)."""
    stub.behaviour = Behaviour(text="Response to user:#### 0", delay_s=0.1)
    config = dict(model="openai/stub", api_base=stub.api_base, cache=False,
                  requests_per_minute=4, max_retries=0)
    t0 = time.monotonic()
    reports = run_jobs(3, dict(config, n=2), tmp_path)
    assert all(e is None for r in reports for e in r["errors"]), reports
    arrivals = sorted(t for t, _ in stub.log)
    assert len(arrivals) == 6
    for i, t in enumerate(arrivals):  # no 60 s window holds more than 4 starts
        assert sum(1 for u in arrivals if t <= u < t + WINDOW_S - 0.5) <= 4, arrivals
    assert arrivals[4] - arrivals[0] >= WINDOW_S - 0.5
    assert time.monotonic() - t0 < 2 * WINDOW_S


def test_the_window_and_the_pause_are_shared_through_the_folder(tmp_path, monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr(limits_module, "_now", lambda: clock[0])
    a = SharedLimiter(tmp_path / "limits", requests_per_minute=3)
    b = SharedLimiter(tmp_path / "limits", requests_per_minute=3)  # another process's
    assert [a._try_start(), b._try_start(), a._try_start()] == [0.0, 0.0, 0.0]
    assert b._try_start() == pytest.approx(WINDOW_S)  # the 4th waits for the 1st to age out
    clock[0] += 20.0
    assert a._try_start() == pytest.approx(WINDOW_S - 20.0)
    clock[0] += WINDOW_S - 20.0 + 0.01
    assert a._try_start() == 0.0
    b.pause(5.0)  # a 429 in one process pauses the others
    assert a._try_start() == pytest.approx(5.0)
    clock[0] += 5.01
    # the window still holds the last 3 starts (t=1000 ones aged out, 1 new one at 1060.01)
    assert a._try_start() == 0.0


def test_limit_settings_are_checked():
    with pytest.raises(ValueError, match="sweep_concurrency must be ≥ 1"):
        CallConfig(sweep_concurrency=0)
    with pytest.raises(ValueError, match="requests_per_minute must be ≥ 1"):
        CallConfig(requests_per_minute=0)
    assert not CallConfig().shared_limits and CallConfig(requests_per_minute=60).shared_limits
