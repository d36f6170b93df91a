"""ROS's own log messages go to the run's log (``oslkit.log``); only warnings reach the console.

**ROS 1.** rospy logs through Python's :mod:`logging`: its internals under ``rospy.*``
(connections made and dropped, the topic manager, shutdown) and ``rosout`` (``rospy.loginfo`` …,
which rospy also publishes on ``/rosout``). Left alone, those records propagate to the root
logger, whose handlers in a run are Hydra's console and the run's ``oslkit.log``: a sensor
unplugged mid-run filled the console with connection chatter, and rospy's ``atexit`` hook logs
``signal_shutdown [atexit]`` at INFO after oslkit's last line (its one error line, when a run
failed). rospy's ``init_node`` also loads ROS's logging config, which gives ``rosout`` a console
handler of its own.

:func:`route_rospy_logs` gives those loggers one handler, :class:`RunLogRouter`, and stops their
propagation: every record goes to the root logger's **file** handlers (the run's log), and only
records of :data:`CONSOLE_LEVEL` (WARNING) and up to the root's other handlers (the console).
The handlers are looked up when a record comes, so it follows whatever the run (Hydra, a test,
a script) has set up; with none, warnings go to Python's last-resort handler (stderr), as any
library's do (rospy's own ``NullHandler`` on ``rospy`` used to swallow them). ``rosout``'s
``/rosout`` publisher (rospy's ``RosOutHandler``) is kept.

**ROS 2.** rcl and rclpy log through rcutils in C, which has no hook into Python's logging, and
oslkit itself never logs through rclpy. :data:`RCL_LOG_ARGS` sets rcl's loggers to WARN when
the context starts, so rcl's console (stderr) carries its warnings and errors only.
"""

from __future__ import annotations

import logging

__all__ = ["CONSOLE_LEVEL", "RCL_LOG_ARGS", "ROSPY_LOGGERS", "RunLogRouter",
           "route_rospy_logs"]

#: the loggers of ROS 1's Python libraries: rospy's internals, rospy.log*'s, rosgraph's
ROSPY_LOGGERS = ("rospy", "rosout", "rosgraph")
#: the lowest level of ROS's records that reaches the console (all of them reach the run's log)
CONSOLE_LEVEL = logging.WARNING
#: rcl's ``--ros-args`` for the level of its loggers (ROS 2: warnings and errors on stderr)
RCL_LOG_ARGS = ("--log-level", "WARN")
#: the class names of the console handlers that ROS's logging config gives ``rosout``
_ROS_CONSOLE_HANDLERS = ("RosStreamHandler",)


class RunLogRouter(logging.Handler):
    """Hands ROS's records to the root logger's handlers: the files (the run's log) every
    record, the others (the console) those of ``console_level`` and up."""

    def __init__(self, console_level: int = CONSOLE_LEVEL) -> None:
        super().__init__(logging.NOTSET)
        self.console_level = console_level

    def emit(self, record: logging.LogRecord) -> None:
        handlers = logging.getLogger().handlers
        if not handlers:  # no logging set up: what Python does with no handler at all
            if record.levelno >= max(self.console_level, logging.lastResort.level):
                logging.lastResort.handle(record)
            return
        for handler in handlers:
            if record.levelno < handler.level:
                continue
            if isinstance(handler, logging.FileHandler) or record.levelno >= self.console_level:
                handler.handle(record)


def route_rospy_logs() -> None:
    """Route ROS 1's loggers (:data:`ROSPY_LOGGERS`) through one :class:`RunLogRouter`.

    Call it before ``import rospy`` (rospy logs "topicmanager initialized" at import) and again
    after ``rospy.init_node``, whose logging config adds a console handler to ``rosout`` and
    turns its propagation back on. Harmless twice.
    """
    for name in ROSPY_LOGGERS:
        logger = logging.getLogger(name)
        for handler in list(logger.handlers):
            if type(handler).__name__ in _ROS_CONSOLE_HANDLERS:
                logger.removeHandler(handler)
        if not any(isinstance(h, RunLogRouter) for h in logger.handlers):
            logger.addHandler(RunLogRouter())
        logger.propagate = False
