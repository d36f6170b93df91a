"""The serial test rig: socat pseudo-terminal pairs, a writer thread, a clock the test moves.

socat is a system package (`apt-get install socat`; .ci/run installs it). Tests wait on events
(the sensor's reader reports each chunk it parsed), never on fixed sleeps.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import pytest

#: generous: a loaded 2-core CI machine
TIMEOUT_S = 30.0


TIMEOUT_S = 30.0


class PtyPair:
    """``socat`` linking two pseudo-terminals: tests write into ``writer_path``, the sensor
    under test opens ``port``."""

    def __init__(self, folder: Path, name: str) -> None:
        if shutil.which("socat") is None:
            # a system package, like ROS 1: skipped with the install command where it is
            # missing, so the README's test command works on a bare machine; CI installs it
            pytest.skip("socat is not installed: apt-get install socat (.ci/run does)")
        self.writer_path, self.port = folder / f"{name}-writer", folder / f"{name}-port"
        self.proc = subprocess.Popen(
            ["socat", "-d", "-d", f"pty,raw,echo=0,link={self.writer_path}",
             f"pty,raw,echo=0,link={self.port}"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        # socat says when both ends exist: wait for that line, not for a while
        for line in self.proc.stderr:
            if "starting data transfer loop" in line:
                break
        else:
            pytest.fail(f"socat did not start: exit {self.proc.wait()}")
        self._drain = threading.Thread(target=self.proc.stderr.read, daemon=True)
        self._drain.start()
        self.fd = os.open(self.writer_path, os.O_RDWR | os.O_NOCTTY)

    def write(self, data: bytes) -> None:
        os.write(self.fd, data)

    def close(self) -> None:
        """Take the port away, as an unplugged USB adapter does."""
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=TIMEOUT_S)
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class Writer(threading.Thread):
    """Writes ``chunks`` into a pty pair, in order, from its own thread; ``repeat`` (a callable
    giving the next chunk) keeps writing until :meth:`stop`."""

    def __init__(self, pair: PtyPair, chunks: Iterable[bytes] = (),
                 repeat: Callable[[int], bytes] | None = None) -> None:
        super().__init__(daemon=True)
        self.pair, self.chunks, self.repeat = pair, list(chunks), repeat
        self.done = threading.Event()
        self._stop_event = threading.Event()

    def run(self) -> None:
        try:
            for chunk in self.chunks:
                self.pair.write(chunk)
            self.done.set()
            k = 0
            while self.repeat is not None and not self._stop_event.wait(0.02):
                self.pair.write(self.repeat(k))
                k += 1
        except OSError:  # the pair was closed under us: the test's point, or its teardown
            pass

    def stop(self) -> None:
        self._stop_event.set()
        self.join(TIMEOUT_S)


def split_at(data: bytes, seed: int = 0) -> list[bytes]:
    """``data`` in chunks of 1…7 bytes, so frames cross write boundaries."""
    rng = np.random.default_rng(seed)
    out, i = [], 0
    while i < len(data):
        n = int(rng.integers(1, 8))
        out.append(data[i:i + n])
        i += n
    return out


class FakeClock:
    """A platform with a clock the test moves (``now_s``): ages without waiting."""

    paced = False

    def __init__(self) -> None:
        self.t = 1000.0

    def now_s(self) -> float:
        return self.t

    def time_s(self, step: int) -> float:
        return float(step)
