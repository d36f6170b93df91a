"""oslkit: a plugin framework for robotic odor source localization.

The public API: the plugin markers (:data:`hookimpl`), the component interfaces
(:mod:`oslkit.interfaces`), the value types (:mod:`oslkit.types`), :class:`Session` and
:func:`compose` to run experiments from Python, and :mod:`oslkit.testing` contract checks.
"""

from __future__ import annotations

import os

# litellm (used by the LLM plugins) reaches for the network when imported unless told to use
# its bundled cost map; set it before anything can import litellm.
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from .hookspecs import hookimpl, hookspec  # noqa: E402

__version__ = "0.1.0"

__all__ = ["Session", "__version__", "compose", "hookimpl", "hookspec"]


def __getattr__(name: str):  # lazy: importing oslkit for hookimpl must stay cheap
    if name == "Session":
        from .session import Session
        return Session
    if name == "compose":
        from .app import compose
        return compose
    raise AttributeError(name)
