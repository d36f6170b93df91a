"""The operator at the robot: lines typed on the terminal (standard input) during a run.

Between trials the operator is asked to put the robot at the next start and press Enter;
during a trial ``a`` Enter aborts it (it ends ``aborted``, the run goes on) and ``q`` Enter stops
the run (like Ctrl-C: the robot stops, the finished trials stay on disk). Lines are read by one
daemon thread per process, so a prompt and the abort key never compete for the input.
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
from typing import IO, Optional

from oslkit.errors import ServiceError

__all__ = ["OperatorConsole", "console"]

log = logging.getLogger(__name__)

ABORT, QUIT = "a", "q"


class OperatorConsole:
    """Reads ``stream`` line by line in a thread; see the module's docstring for the keys."""

    def __init__(self, stream: Optional[IO[str]] = None, out: Optional[IO[str]] = None) -> None:
        self.stream = stream if stream is not None else sys.stdin
        self.out = out if out is not None else sys.stderr
        self._lines: "queue.Queue[Optional[str]]" = queue.Queue()
        self._abort = threading.Event()
        self._quit = threading.Event()
        self._closed = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def start(self) -> "OperatorConsole":
        if self._thread is None:
            self._thread = threading.Thread(target=self._read, name="operator-console",
                                            daemon=True)
            self._thread.start()
        return self

    def _read(self) -> None:
        try:
            for line in self.stream:
                key = line.strip().lower()
                if key == ABORT:
                    log.warning("operator: abort the trial (%r)", ABORT)
                    self._abort.set()
                elif key == QUIT:
                    log.warning("operator: stop the run (%r)", QUIT)
                    self._quit.set()
                self._lines.put(key)
        except (OSError, ValueError):  # a closed or unreadable stream: as at its end
            pass
        self._closed.set()
        self._lines.put(None)

    def say(self, text: str) -> None:
        """A line for the operator (and the run's log)."""
        log.info("operator: %s", text)
        try:
            self.out.write(f"\n>>> {text}\n")
            self.out.flush()
        except (OSError, ValueError):
            pass

    def wait_for_enter(self, text: str) -> None:
        """Show ``text`` and wait until the operator presses Enter; ``q`` stops the run
        (KeyboardInterrupt), and an input that ends first is a ServiceError."""
        self.start()
        self._abort.clear()
        while True:  # drop what was typed before the question
            try:
                if self._lines.get_nowait() is None:
                    self._lines.put(None)
                    break
            except queue.Empty:
                break
        self.say(f"{text} [Enter: go, {QUIT} Enter: stop the run]")
        while True:
            key = self._lines.get()
            if key is None:
                self._lines.put(None)
                raise ServiceError("the operator's input (standard input) ended while the run "
                                   "waited for Enter; run in a terminal, or set "
                                   "hardware.prompt=false to trust that the robot stands at "
                                   "each start (hardware.return_to_start=true drives it there)")
            if key == QUIT:
                raise KeyboardInterrupt("the operator stopped the run")
            if key in ("", ABORT):
                self._abort.clear()
                return

    def take_abort(self) -> bool:
        """Whether the operator asked to abort the trial since the last call (then cleared)."""
        if self._abort.is_set():
            self._abort.clear()
            return True
        return False

    def check_quit(self) -> None:
        """KeyboardInterrupt when the operator asked to stop the run."""
        if self._quit.is_set():
            self._quit.clear()
            raise KeyboardInterrupt("the operator stopped the run")


_CONSOLE: Optional[OperatorConsole] = None
_LOCK = threading.Lock()


def console() -> OperatorConsole:
    """The process's console on standard input (one reader for the whole process)."""
    global _CONSOLE
    with _LOCK:
        if _CONSOLE is None:
            _CONSOLE = OperatorConsole().start()
        return _CONSOLE
