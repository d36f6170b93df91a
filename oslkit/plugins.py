"""The plugin manager factory.

Every plugin, first-party or not, is found through the entry-point group ``oslkit``. There is no
module-global manager: each call builds a fresh one (tests rely on that).
"""

from __future__ import annotations

import importlib.metadata as md
import logging
from typing import Iterable

import pluggy

from . import hookspecs
from .errors import PluginError

__all__ = ["ENTRY_POINT_GROUP", "PluginManager", "make_plugin_manager"]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "oslkit"


class PluginManager(pluggy.PluginManager):
    """A pluggy manager that also remembers which distribution each plugin came from."""

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT)
        #: plugin name → (distribution name, version)
        self.distributions: dict[str, tuple[str, str]] = {}


def make_plugin_manager(*, load_entry_points: bool = True,
                        plugins: Iterable[object] = (),
                        disabled: Iterable[str] = ()) -> PluginManager:
    """Build a plugin manager with oslkit's hookspecs.

    Args:
        load_entry_points: load every plugin of the ``oslkit`` entry-point group.
        plugins: extra plugin objects (modules or instances) to register, e.g. in tests.
        disabled: entry-point names not to load.

    Raises:
        PluginError: a plugin failed to import, two distributions use one plugin name, or a
            plugin implements a hook that does not exist (a misspelt hook name).
    """
    pm = PluginManager()
    pm.add_hookspecs(hookspecs)
    skip = set(disabled)
    if load_entry_points:
        for ep in sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            if ep.name in skip:
                continue
            dist = (ep.dist.name, ep.dist.version) if ep.dist else ("?", "?")
            if pm.get_plugin(ep.name) is not None:
                other = pm.distributions.get(ep.name, ("?", "?"))
                raise PluginError(
                    f"two installed distributions declare the oslkit plugin {ep.name!r}: "
                    f"{other[0]} {other[1]} and {dist[0]} {dist[1]}; uninstall one of them")
            try:
                plugin = ep.load()
            except Exception as exc:  # a broken third-party plugin must not look like our bug
                raise PluginError(f"plugin {ep.name!r} from {dist[0]} {dist[1]} failed to load "
                                  f"({ep.value}): {type(exc).__name__}: {exc}") from exc
            pm.register(plugin, name=ep.name)
            pm.distributions[ep.name] = dist
            log.debug("loaded plugin %s from %s %s", ep.name, *dist)
    for plugin in plugins:
        pm.register(plugin)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {exc.plugin!r} implements a hook that oslkit does not "
                          f"define: {exc}. Hooks are listed in oslkit.hookspecs.") from exc
    return pm
