"""Optional dependencies: heavy libraries imported when a component that needs them is built.

Loading a plugin module (which the entry points do for every run) must stay cheap, so torch,
litellm, qdrant-client and the sentence embedder are never imported at module level by a
first-party plugin. A component imports what it needs when it is built, through
:func:`require`, which turns a missing library into one sentence naming the pip command::

    torch = require("torch", by="policy=dqn", extra="dqn")
    # policy=dqn needs torch, which is not installed: pip install 'oslkit[dqn]'

The extras are declared in ``pyproject.toml`` (``dqn``, ``rl``, ``llm``, ``memory``, ``all``).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import ConfigError

__all__ = ["MissingDependencyError", "require"]


class MissingDependencyError(ConfigError):
    """A component needs an optional library that is not installed (or does not import)."""


def require(module: str, *, by: str, extra: str | None = None,
            package: str | None = None) -> ModuleType:
    """Import ``module`` for ``by`` (e.g. ``"policy=dqn"``) and return it.

    Args:
        module: the module to import (``"torch"``, ``"qdrant_client"``).
        by: what needs it, as the user chose it (a config choice or a command).
        extra: the oslkit extra that installs it; None for a core dependency.
        package: its name on PyPI when that differs from ``module`` (``"qdrant-client"``).

    Raises:
        MissingDependencyError: the module is not installed, or is installed but fails to import.
    """
    package = package or module
    target = f"'oslkit[{extra}]'" if extra else package
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        root = module.split(".")[0]
        if exc.name in (module, root):
            raise MissingDependencyError(f"{by} needs {package}, which is not installed: "
                                         f"pip install {target}") from None
        reason = exc
    except ImportError as exc:
        reason = exc
    raise MissingDependencyError(f"{by} needs {package}, which is installed but fails to import "
                                 f"({type(reason).__name__}: {reason}); reinstall {package}"
                                 ) from None
