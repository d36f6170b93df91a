"""ROS's own log messages (issue 20): rospy's loggers go to the run's log (``oslkit.log``), only
their warnings to the console too; rcl's console (ROS 2) carries warnings and errors only.

In this process (ROS 1: rospy's node on the test master, ``ros_transport``) with handlers like a
run's: a file handler (the run's log) and a console handler on the root logger; ROS 2 in a
subprocess of its own (``ros2_nodes.py log``), its stderr being rcl's console. The CLI's side,
a run that fails before its first trial ending with its error line, is in
test_robot_end_to_end.py (no master).
"""

from __future__ import annotations

import io
import logging
from pathlib import Path
from typing import Iterator

import pytest


@pytest.fixture
def run_log(tmp_path: Path) -> Iterator[tuple[io.StringIO, Path]]:
    """The root logger with a run's two handlers at INFO: (the console's text, the log file)."""
    root = logging.getLogger()
    console_text = io.StringIO()
    console = logging.StreamHandler(console_text)
    path = tmp_path / "oslkit.log"
    file = logging.FileHandler(path, encoding="utf-8")
    level = root.level
    root.addHandler(console)
    root.addHandler(file)
    root.setLevel(logging.INFO)
    try:
        yield console_text, path
    finally:
        root.removeHandler(console)
        root.removeHandler(file)
        file.close()
        root.setLevel(level)


def test_rospys_messages_go_to_the_runs_log_and_only_warnings_to_the_console(
        ros_transport, run_log, capfd):
    import rospy

    console, path = run_log
    logging.getLogger("rospy.internal").info("topic[/oslkit/gas] removing connection")
    logging.getLogger("rospy.core").info("signal_shutdown [atexit]")  # its atexit hook's line
    rospy.loginfo("a rosout message")
    rospy.logwarn("a rosout warning")
    said = console.getvalue()
    written = path.read_text(encoding="utf-8")
    out, err = capfd.readouterr()  # ROS's own console handler (rosout) writes here
    for text in ("removing connection", "signal_shutdown [atexit]", "a rosout message",
                 "a rosout warning"):
        assert text in written, (text, written)
    assert "a rosout warning" in said
    for text in ("removing connection", "signal_shutdown", "a rosout message"):
        assert text not in said, said
        assert text not in out + err, out + err
    assert said.count("a rosout warning") == 1 and "a rosout warning" not in out + err


def test_rospys_warnings_reach_stderr_where_logging_is_not_set_up(ros_transport, capfd):
    """No handlers at all (a script): the warnings go to Python's last-resort handler (stderr),
    as any library's do; rospy's own NullHandler used to swallow them."""
    root = logging.getLogger()
    saved = list(root.handlers)
    root.handlers[:] = []
    try:
        logging.getLogger("rospy.internal").info("quiet chatter")
        logging.getLogger("rospy.internal").warning("a warning of rospy's")
    finally:
        root.handlers[:] = saved
    err = capfd.readouterr().err
    assert "a warning of rospy's" in err and "quiet chatter" not in err


def test_rcls_console_carries_warnings_only(ros2_node):
    node = ros2_node("log")
    assert node.next() == {"logged": True}
    node.stop()
    said = node.output()
    assert "rcl warning: worth seeing" in said, said
    assert "rcl info: chatter" not in said, said
