"""Shared fixtures of the core test suite.

* ``cache_dir``: one session-wide temporary cache, so generated wind-tunnel frames are made once
  per test session and never land in the user's ``~/.cache`` or the repository.
* ``make_session``: compose a config from overrides (as the command line would) and build a
  :class:`oslkit.session.Session`; every session is closed at the end of the test.
* ``run_cli``: run ``python -m oslkit …`` as a subprocess in a temporary working directory.
* ``FakePlugin``: a plugin object (for a fresh plugin manager) that registers given classes.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Callable, Iterator, Mapping, Sequence

import pytest

from oslkit import hookimpl
from testenv import cli_env, data_rows  # noqa: F401  (also imported by test modules)


@pytest.fixture(autouse=True)
def _root_logging_restored() -> Iterator[None]:
    """Remove the handlers a test left on the root logger (an in-process ``oslkit.app.main``
    run lets Hydra add console handlers on pytest's capture streams). Left there, they outlive
    the streams: rospy's exit-time log message then prints a logging error at the very end."""
    import logging

    root = logging.getLogger()
    before = list(root.handlers)
    yield
    for handler in list(root.handlers):
        if handler not in before:
            root.removeHandler(handler)


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache folder shared by the whole test session (passed as ``cache_dir=…``)."""
    return tmp_path_factory.mktemp("oslkit-cache")


@pytest.fixture
def make_session(cache_dir: Path) -> Iterator[Callable[..., object]]:
    """``make_session(*overrides, run_dir=None, pm=None)`` → a built Session (closed on teardown).

    The shared cache and ``output.progress=false`` come first, so a test's overrides win.
    """
    from oslkit.app import compose
    from oslkit.session import Session

    sessions: list[Session] = []

    def _make(*overrides: str, run_dir: Path | None = None, pm=None) -> Session:
        cfg = compose([f"cache_dir={cache_dir}", "output.progress=false", *overrides])
        session = Session(cfg, run_dir=run_dir, pm=pm)
        sessions.append(session)
        return session

    yield _make
    for session in sessions:
        session.close()


@pytest.fixture
def cli_environ(cache_dir: Path) -> dict[str, str]:
    """The environment for a CLI subprocess a test starts itself (see :func:`cli_env`)."""
    return cli_env(cache_dir)


def _default_sigint() -> None:
    # A child of a shell job may inherit SIGINT as ignored, and Python then never raises
    # KeyboardInterrupt; restore the default so the Ctrl-C test sees what a terminal user sees.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def run_cli(tmp_path: Path, cache_dir: Path) -> Callable[..., tuple[int, str, str]]:
    """``run_cli(*args, cwd=None, timeout=300, cache=True)`` → (returncode, stdout, stderr).

    Runs in ``tmp_path`` by default; ``cache=True`` appends ``cache_dir=<the test cache>`` (leave
    it off for subcommands such as ``plugins``, which take no overrides).
    """

    def _run(*args: str, cwd: Path | None = None, timeout: float = 300,
             cache: bool = True) -> tuple[int, str, str]:
        argv = [sys.executable, "-m", "oslkit", *args]
        if cache:
            argv.append(f"cache_dir={cache_dir}")
        proc = subprocess.run(argv, cwd=cwd or tmp_path, env=cli_env(cache_dir),
                              capture_output=True, text=True, encoding="utf-8",
                              timeout=timeout, preexec_fn=_default_sigint)
        return proc.returncode, proc.stdout, proc.stderr

    return _run


@pytest.fixture
def start_cli(tmp_path: Path, cache_dir: Path) -> Iterator[Callable[..., subprocess.Popen]]:
    """``start_cli(*args)`` → a running ``python -m oslkit`` Popen (killed on teardown)."""
    procs: list[subprocess.Popen] = []

    def _start(*args: str, cwd: Path | None = None) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-m", "oslkit", *args, f"cache_dir={cache_dir}"],
                                cwd=cwd or tmp_path, env=cli_env(cache_dir),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                encoding="utf-8", preexec_fn=_default_sigint)
        procs.append(proc)
        return proc

    yield _start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        try:
            proc.communicate(timeout=30)
        except Exception:  # teardown must not mask the test's own failure
            pass


class FakePlugin:
    """A plugin object registering ``components`` ({kind: {name: cls}}) under ``name``, through
    the registration hook of each kind it is given (``register_policies`` for ``policy`` …).

    pluggy names a registered object after its ``__name__``, so errors can be checked for it.
    """

    def __init__(self, name: str, components: Mapping[str, Mapping[str, type]]) -> None:
        from oslkit.kinds import kind as kind_row

        self.__name__ = name
        self.components = components
        for kind in components:  # one hook implementation per kind given, as a plugin has
            setattr(self, kind_row(kind).hook, self._hook(kind))

    def _hook(self, kind: str) -> Callable[..., None]:
        def register_kind(register: Callable[[str, type], None]) -> None:
            for name, cls in self.components.get(kind, {}).items():
                register(name, cls)

        return hookimpl(register_kind)


@pytest.fixture
def fake_plugin() -> type[FakePlugin]:
    return FakePlugin


@pytest.fixture
def read_csv() -> Callable[[Path], list[dict[str, str]]]:
    return data_rows


def overrides_fixed_start(positions: Sequence[Sequence[float]]) -> list[str]:
    """Overrides that start trial i at ``positions[i % len(positions)]``."""
    pts = ",".join(f"[{x:g},{y:g}]" for x, y in positions)
    return ["episode.start.mode=fixed", f"episode.start.positions=[{pts}]",
            f"episode.trials={len(positions)}"]


@pytest.fixture
def fixed_start() -> Callable[[Sequence[Sequence[float]]], list[str]]:
    return overrides_fixed_start
