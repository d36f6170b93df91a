"""User-facing errors.

Anything derived from :class:`OslkitError` is a user mistake or an environment problem with a
message that says what was wrong, where, and what is allowed. The command line prints the
message (no traceback) and exits with the error's ``exit_status`` (2 for a mistake in the
command or config, 3 for a service that failed during the run); library callers can catch the
class.
"""

from __future__ import annotations

__all__ = ["ConfigError", "DuplicateComponentError", "OslkitError", "PluginError",
           "ServiceError", "UnknownComponentError"]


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
