"""Fixtures of the LLM backend tests.

* ``stub``: a started :class:`stub_openai.StubServer` on 127.0.0.1 (stopped on teardown); set
  ``stub.behaviour`` to make it slow, fail or answer garbage.
* ``make_backend``: build a backend class with config overrides, a temporary cache folder and
  the contract context; every backend is closed on teardown.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # stub_openai, next to this file

from stub_openai import StubServer  # noqa: E402

from oslkit.interfaces import BuildContext  # noqa: E402


@pytest.fixture
def stub() -> Iterator[StubServer]:
    server = StubServer().start()
    yield server
    server.stop()


@pytest.fixture
def llm_context(tmp_path: Path) -> BuildContext:
    return BuildContext(slot="llm_backend", rng=np.random.default_rng(0), cache_dir=tmp_path / "cache")


@pytest.fixture
def make_backend(llm_context: BuildContext) -> Iterator[Callable[..., Any]]:
    built: list[Any] = []

    def _make(cls: type, **overrides: Any) -> Any:
        backend = cls(cls.Config(**overrides), llm_context)
        built.append(backend)
        return backend

    yield _make
    for backend in built:
        backend.close()
