"""The real sensors' raw frames on disk: ``<run_dir>/frames/<device>.csv``, and a reader.

Every real sensor (``mq3_serial``, ``windsonic_serial``, ``mq3_ros``, ``windsonic_ros``) of a
run that has an output folder appends each frame it receives to one CSV file, so that a real
run can be looked at, frame by frame, next to its ``steps.csv`` (file format: the "Raw frames"
section of docs/hardware.md):

* :class:`FrameLog`: one file. Rows are queued from the reader thread or the ROS callback
  (no file I/O there) and written and flushed by a thread of its own every :data:`FLUSH_S`
  seconds and at :meth:`FrameLog.close`: a run stopped by Ctrl-C or an error keeps every frame
  received (the session closes its components on every path; the rows still queued when the
  interpreter exits are written too); a killed process loses at most the last
  :data:`FLUSH_S` seconds.
* :class:`RecordingParser`: wraps a device parser (:mod:`.protocols`) so that every valid frame
  *and every dropped one*, with its reason and raw bytes, is reported; the parsers themselves
  stay unchanged (they are shared with the robot-side node).
* :func:`read_frames`: a file back as columns of numpy arrays.

The rows name the batch of trials and the loop step of the last ``read()`` before the frame
arrived (``batch``, ``step``), the key of ``steps.csv`` (``trial``, ``step``) when trials run one
at a time (``episode.batch_size=1``, the hardware case).
"""

from __future__ import annotations

import atexit
import codecs
import csv
import logging
import threading
import weakref
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

__all__ = ["FLUSH_S", "FrameLog", "HEAD_COLUMNS", "MQ3_COLUMNS", "RecordingParser",
           "WINDSONIC_COLUMNS", "escape_raw", "frame_columns", "read_frames", "unescape_raw"]

log = logging.getLogger(__name__)

#: the longest a received frame waits in memory before it is written and flushed (s)
FLUSH_S = 0.5

#: the columns every frame file starts with
HEAD_COLUMNS = ("recv_time_s", "stamp_s", "batch", "step", "valid", "reason")
#: the device's own fields (after :data:`HEAD_COLUMNS`; then ``raw``)
MQ3_COLUMNS = ("seq", "adc_counts", "status")
WINDSONIC_COLUMNS = ("direction_deg", "speed_mps", "x_mps", "y_mps", "speed", "units", "status")
#: the columns :func:`read_frames` keeps as text
TEXT_COLUMNS = ("reason", "units", "raw")

#: the raw bytes kept of one frame (a frame is < 30 bytes; garbage runs are cut here)
MAX_RAW_BYTES = 200

# the files open in this process, so that two sensors of one device get two files
_open_paths: set[Path] = set()
_open_lock = threading.Lock()
# the logs open now: flushed when the interpreter exits without closing them
_open_logs: "weakref.WeakSet[FrameLog]" = weakref.WeakSet()


@atexit.register
def _flush_open_logs() -> None:
    for frame_log in list(_open_logs):
        frame_log.flush()


def escape_raw(data: bytes) -> str:
    """``data`` as printable ASCII, control bytes escaped (``\\x02Q,229,…\\x0316``), without
    its line end; :func:`unescape_raw` gives the bytes back."""
    return data.strip(b"\r\n").decode("latin-1").encode("unicode_escape").decode("ascii")


def unescape_raw(text: str) -> bytes:
    """The bytes of a ``raw`` cell (:func:`escape_raw`'s inverse)."""
    return codecs.decode(text, "unicode_escape").encode("latin-1")


class FrameLog:
    """Appends rows to one CSV file from any thread; written and flushed every ``flush_s``.

    Args:
        path: the file (its folder is made); written afresh.
        columns: the header.
        flush_s: the longest a row waits in memory.
    """

    def __init__(self, path: Path, columns: Sequence[str], *, flush_s: float = FLUSH_S) -> None:
        self.path, self.columns, self.flush_s = Path(path), tuple(columns), flush_s
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh, lineterminator="\n")
        self._writer.writerow(self.columns)
        self._fh.flush()
        self._rows: list[Sequence[Any]] = []
        self._lock = threading.Lock()  # the queue
        self._io_lock = threading.Lock()  # the file
        self._wake = threading.Event()
        self._closed = False
        self._failed = False
        #: rows written to the file so far
        self.rows_written = 0
        self._thread = threading.Thread(target=self._run, name=f"oslkit-frames-{self.path.stem}",
                                        daemon=True)
        self._thread.start()
        _open_logs.add(self)

    @classmethod
    def for_sensor(cls, run_dir: Path, stem: str, slot: str, columns: Sequence[str],
                   **kwargs: Any) -> "FrameLog":
        """``run_dir/frames/<stem>.csv``, or ``<stem>-<slot key>.csv`` when another sensor of
        this process has that file open (two MQ-3s in one run)."""
        folder = Path(run_dir) / "frames"
        with _open_lock:
            path = folder / f"{stem}.csv"
            if path.resolve() in _open_paths:
                path = folder / f"{stem}-{slot.rsplit('.', 1)[-1]}.csv"
            _open_paths.add(path.resolve())
        try:
            return cls(path, columns, **kwargs)
        except BaseException:
            with _open_lock:
                _open_paths.discard(path.resolve())
            raise

    def write(self, row: Sequence[Any]) -> None:
        """Queue one row (cells: numbers, text, None for an empty cell); no I/O here."""
        with self._lock:
            if not self._closed:
                self._rows.append(row)

    def flush(self) -> None:
        """Write and flush what is queued now."""
        with self._lock:
            rows, self._rows = self._rows, []
        if not rows:
            return
        with self._io_lock:
            if self._failed or self._fh.closed:
                return
            try:
                self._writer.writerows(rows)
                self._fh.flush()
                self.rows_written += len(rows)
            except (OSError, ValueError) as exc:  # a full disk: the run goes on without frames
                self._failed = True
                log.warning("cannot write %s (%s); the run goes on without recording these "
                            "frames", self.path, exc)

    def _run(self) -> None:
        while not self._wake.wait(self.flush_s):
            self.flush()

    def close(self) -> None:
        """Write what is left and close the file (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._wake.set()
        self._thread.join(timeout=10.0)
        try:
            self.flush()  # what was queued before the close
        finally:
            with self._io_lock:
                self._fh.close()
            _open_logs.discard(self)
            with _open_lock:
                _open_paths.discard(self.path.resolve())


class RecordingParser:
    """A device parser that also reports every frame it validates and every one it drops.

    Feeds ``parser`` one byte at a time (the rates are a few hundred bytes per second) and
    keeps the bytes of the frame in progress: a frame starts at ``start`` (``$``, STX) and a
    dropped one ends at the next start or line end. ``on_frame(frame, raw)`` is called for
    every valid frame, ``on_drop(reason, raw, status)`` for every drop (``status``: the status
    code for ``status``/``device_error`` drops, else None). ``stats`` and ``flush`` are the
    parser's, so it stands in for it (:class:`.serial_link.SerialLink`).
    """

    def __init__(self, parser: Any, start: bytes, on_frame: Callable[[Any, bytes], None],
                 on_drop: Callable[[str, bytes, Any], None]) -> None:
        self.parser, self._start = parser, start[0]
        self.on_frame, self.on_drop = on_frame, on_drop
        self._raw = bytearray()
        self._pending: list[tuple[str, Any]] = []  # drops waiting for the end of their bytes
        self._dropped = dict(parser.stats.dropped)

    @property
    def stats(self) -> Any:
        return self.parser.stats

    def _new_drops(self) -> list[tuple[str, Any]]:
        stats = self.parser.stats
        if stats.dropped == self._dropped:
            return []
        out = [(reason, stats.last_status if reason in ("status", "device_error") else None)
               for reason, n in stats.dropped.items() for _ in range(n - self._dropped[reason])]
        self._dropped = dict(stats.dropped)
        return out

    def _emit_pending(self, raw: bytes) -> None:
        for reason, status in self._pending:
            self.on_drop(reason, raw, status)
        self._pending = []

    def feed(self, data: bytes) -> list:
        frames_out: list = []
        feed = self.parser.feed
        for i in range(len(data)):
            byte = data[i:i + 1]
            starts = byte[0] == self._start
            if starts:  # whatever was in progress ends here
                before, self._raw = bytes(self._raw), bytearray(byte)
                self._emit_pending(before)
            elif len(self._raw) < MAX_RAW_BYTES:
                self._raw += byte
            frames = feed(byte)
            drops = self._new_drops()
            if drops:
                if starts:  # a frame cut short by this new one
                    for reason, status in drops:
                        self.on_drop(reason, before, status)
                else:
                    self._pending += drops
            for frame in frames:
                self._emit_pending(bytes(self._raw))
                self.on_frame(frame, bytes(self._raw))
                self._raw = bytearray()
                frames_out.append(frame)
            if byte == b"\n":
                self._emit_pending(bytes(self._raw))
                self._raw = bytearray()
        return frames_out

    def flush(self) -> None:
        self.parser.flush()
        self._pending += self._new_drops()
        self.finish()

    def finish(self) -> None:
        """Report the drops still waiting for the end of their bytes (the stream stopped)."""
        self._emit_pending(bytes(self._raw))


def read_frames(path: Path | str) -> dict[str, np.ndarray]:
    """A frame file as columns: numbers as float64 arrays (NaN where empty), integer columns
    as int64 where no cell is empty, ``reason``, ``units`` and ``raw`` as text. Use
    :func:`unescape_raw` for a raw cell's bytes. A file cut mid-row (a killed run) is read up
    to its last whole row."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ValueError(f"{path}: empty, not a frame file (no header)")
    header, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    return {name: _column(name, [r[k] for r in body]) for k, name in enumerate(header)}


def _column(name: str, cells: list[str]) -> np.ndarray:
    if name in TEXT_COLUMNS:
        return np.array(cells, dtype=str)
    if cells and all(c.lstrip("-").isdigit() for c in cells):
        return np.array([int(c) for c in cells], dtype=np.int64)
    return np.array([float(c) if c else np.nan for c in cells], dtype=np.float64)


def frame_columns(device_columns: Iterable[str]) -> tuple[str, ...]:
    """The header of a device's frame file."""
    return (*HEAD_COLUMNS, *device_columns, "raw")
