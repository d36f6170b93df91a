"""Fixtures of the memory tests (helpers in ``_memdata``).

* ``minilm``: the real all-MiniLM-L6-v2 embedder, loaded once per test session (a few seconds);
  the load is watched for network connections, which must not happen (offline use).
* ``hashing_store``: an open in-memory collection filled by the ``hashing`` embedder.
* ``experiences``: a few experiences in the paper's wording.
* ``run_python``: run a Python snippet in a fresh interpreter (a second process).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Callable, Iterator

import pytest

from oslkit_plugins.memory import StoreConfig, make_embedder, open_store
from oslkit_plugins.memory.embedders import MiniLMEmbedder

from _memdata import make_experiences


@pytest.fixture
def experiences() -> list:
    return make_experiences()


@pytest.fixture
def hashing_store(experiences):
    """An in-memory collection of ``experiences`` embedded with ``hashing`` (64 dimensions)."""
    embedder = make_embedder("hashing", {"dim": 64})
    store = open_store(StoreConfig(embedder="hashing", embedder_options={"dim": 64}),
                       embedder=embedder)
    store.add(experiences)
    yield store
    store.close()


@pytest.fixture(scope="session")
def minilm() -> MiniLMEmbedder:
    """The real embedder, built fresh (not from the shared cache) while every attempt to open a
    network connection is recorded and refused."""
    attempts: list[object] = []
    original = socket.socket.connect

    def refuse(self, address, *args):  # pragma: no cover - only runs if something dials out
        attempts.append(address)
        raise OSError("network access refused by the memory tests")

    socket.socket.connect = refuse  # type: ignore[method-assign]
    try:
        embedder = MiniLMEmbedder()
        embedder.embed(["warm up"])  # loads the model
    finally:
        socket.socket.connect = original  # type: ignore[method-assign]
    assert attempts == [], f"loading all-MiniLM-L6-v2 tried to connect to {attempts}"
    return embedder


@pytest.fixture
def run_python(tmp_path: Path) -> Callable[..., subprocess.CompletedProcess]:
    """``run_python(code, env=None, timeout=120)`` → CompletedProcess (text, captured)."""

    def _run(code: str, *, env: dict[str, str] | None = None,
             timeout: float = 120) -> subprocess.CompletedProcess:
        full = dict(os.environ, PYTHONIOENCODING="utf-8", **(env or {}))
        return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path,
                              env=full, capture_output=True, text=True, timeout=timeout)

    return _run


@pytest.fixture
def start_python(tmp_path: Path) -> Iterator[Callable[..., subprocess.Popen]]:
    """``start_python(code)`` → a running interpreter (stdin/stdout pipes), killed on teardown."""
    procs: list[subprocess.Popen] = []

    def _start(code: str) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path,
                                env=dict(os.environ, PYTHONIOENCODING="utf-8"),
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        return proc

    yield _start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)
        for pipe in (proc.stdin, proc.stdout, proc.stderr):
            if pipe is not None and not pipe.closed:
                pipe.close()
