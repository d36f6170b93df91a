"""User-facing errors.

Anything derived from :class:`OslkitError` is a user mistake or an environment problem with a
message that says what was wrong, where, and what is allowed. The command line prints every one
the same way, whether it is raised while the config is checked at startup or while the job runs
(a component built at run start, a service lost mid-run): ``oslkit: error: <message>`` (a
subcommand's: ``oslkit <command>: error: …``), the last line on stderr, also in the run's
``oslkit.log`` once there is a run, no traceback; it exits with the error's ``exit_status`` (2
for a mistake in the command or config or a missing library, 3 for a service that failed
during the run). Library callers can catch the class.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    from .types import Outcome

__all__ = ["ConfigError", "DuplicateComponentError", "OslkitError", "PluginError",
           "ServiceError", "Terminated", "TrialAborted", "UnknownComponentError"]


class OslkitError(Exception):
    """Base of every error oslkit reports to a user without a traceback."""

    exit_status = 2


class ConfigError(OslkitError):
    """A config value or key is wrong; the message names the key and what is allowed."""


class UnknownComponentError(ConfigError):
    """A config names a component that no installed plugin registers."""


class DuplicateComponentError(OslkitError):
    """Two plugins register the same name for one kind."""


class PluginError(OslkitError):
    """A plugin failed to load or registered something invalid."""


class ServiceError(OslkitError):
    """A service a component depends on (an LLM server, a memory server, a robot) failed during
    a run so often that going on would produce results it did not make. The run stops; trials
    that had finished are kept."""

    exit_status = 3


class TrialAborted(OslkitError):
    """Raised by a component or a hook during a step to end trials now, the run going on.

    The loop (:func:`oslkit.loop.run_batch`) catches it: the robots named end at this step with
    ``outcome`` (``aborted`` by default; a geofence says ``out_of_bounds``) and ``reason`` in
    their TrialResult, the actuator is stopped if no robot of the batch is left, and the next
    trial starts. Robots of the batch it does not name repeat the step (they sense and decide
    again), so raise it before anything irreversible where you can.

    Args:
        reason: one sentence for ``trials.csv``'s ``reason`` column and the log.
        agent_ids: the robots' indices in the batch (as in ``Observation.agent_ids``); None: every
            active robot.
        outcome: how the trials end.

    Outside the loop (e.g. a reinforcement-learning environment) it is an error like any other.
    """

    exit_status = 3

    def __init__(self, reason: str, agent_ids: "Sequence[int] | None" = None,
                 outcome: "Outcome | None" = None) -> None:
        from .types import Outcome

        super().__init__(reason)
        self.reason = reason
        self.agent_ids = None if agent_ids is None else [int(i) for i in agent_ids]
        self.outcome = Outcome.ABORTED if outcome is None else Outcome(outcome)


class Terminated(KeyboardInterrupt):
    """SIGTERM during a run (``kill``, a cluster's scheduler, systemd), raised in the main thread
    like Ctrl-C so that every ``finally`` runs: the robot is stopped, the finished trials stay
    on disk. The command line exits with 143 (128 + SIGTERM) instead of Ctrl-C's 130."""

    exit_status = 143
