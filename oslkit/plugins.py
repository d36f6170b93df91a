"""The plugin manager factory.

Every plugin, first-party or not, is found through the entry-point group ``oslkit``. There is no
module-global manager: each call builds a fresh one (tests rely on that).

``OSLKIT_DISABLE_PLUGINS=name,…`` (entry-point names, as ``python -m oslkit plugins`` lists
them) skips installed plugins, like pytest's ``-p no:name``: their modules are not imported and
pluggy blocks their names.
"""

from __future__ import annotations

import importlib.metadata as md
import logging
import os
from dataclasses import dataclass
from typing import Iterable, Mapping

import pluggy

from . import hookspecs
from .errors import PluginError

__all__ = ["DISABLE_ENV", "ENTRY_POINT_GROUP", "HOOK_SORTS", "PluginHooks", "PluginManager",
           "disabled_from_env", "hook_sort", "make_plugin_manager", "plugin_hooks"]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "oslkit"
#: comma-separated entry-point names of installed plugins not to load
DISABLE_ENV = "OSLKIT_DISABLE_PLUGINS"

#: unknown names already warned about (a run builds more than one manager; warn once)
_warned: set[str] = set()


class PluginManager(pluggy.PluginManager):
    """A pluggy manager that also remembers which distribution each plugin came from."""

    def __init__(self) -> None:
        super().__init__(hookspecs.PROJECT)
        #: plugin name → (distribution name, version)
        self.distributions: dict[str, tuple[str, str]] = {}
        #: installed plugins that were not loaded: name → (distribution name, version)
        self.disabled: dict[str, tuple[str, str]] = {}


def disabled_from_env(environ: Mapping[str, str] = os.environ) -> set[str]:
    """The plugin names listed in ``OSLKIT_DISABLE_PLUGINS`` (commas, blanks ignored)."""
    return {name.strip() for name in environ.get(DISABLE_ENV, "").split(",") if name.strip()}


def make_plugin_manager(*, load_entry_points: bool = True,
                        plugins: Iterable[object] = (),
                        disabled: Iterable[str] = ()) -> PluginManager:
    """Build a plugin manager with oslkit's hookspecs.

    Args:
        load_entry_points: load every plugin of the ``oslkit`` entry-point group.
        plugins: extra plugin objects (modules or instances) to register, e.g. in tests.
        disabled: entry-point names not to load, besides those of ``OSLKIT_DISABLE_PLUGINS``;
            a name no installed plugin has is logged as a warning, not an error.

    Raises:
        PluginError: a plugin failed to import, two distributions use one plugin name, or a
            plugin implements a hook that does not exist (a misspelt hook name).
    """
    pm = PluginManager()
    pm.add_hookspecs(hookspecs)
    from_env = disabled_from_env()
    skip = set(disabled) | from_env
    if load_entry_points:
        installed = sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
        for ep in installed:
            dist = (ep.dist.name, ep.dist.version) if ep.dist else ("?", "?")
            if ep.name in skip:
                pm.set_blocked(ep.name)
                pm.disabled[ep.name] = dist
                log.debug("plugin %s from %s %s is disabled", ep.name, *dist)
                continue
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
        names = {ep.name for ep in installed}
        _warn_unknown(from_env - names, DISABLE_ENV, names)
        _warn_unknown(set(disabled) - names, "make_plugin_manager(disabled=…)", names)
    for plugin in plugins:
        pm.register(plugin)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {exc.plugin!r} implements a hook that oslkit does not "
                          f"define: {exc}. Hooks are listed in oslkit.hookspecs.") from exc
    return pm


def _warn_unknown(unknown: set[str], where: str, installed: set[str]) -> None:
    """Log (once per process and name) a name asked to be disabled that no plugin has."""
    new = sorted(unknown - _warned)
    if new:
        _warned.update(new)
        log.warning("%s names %s, but no installed plugin has that name, so it disables nothing; "
                    "installed plugins: %s", where, ", ".join(map(repr, new)),
                    ", ".join(sorted(installed)))


# ----------------------------------------------------------------------------- what plugins do
#: the three sorts of hook (see :mod:`oslkit.hookspecs`), in the order listings show them
HOOK_SORTS = ("registration", "observer", "veto")

#: every hook, in the order oslkit.hookspecs defines them (listings follow it, not the alphabet)
_HOOK_ORDER: dict[str, int] = {
    name: i for i, name in enumerate(n for n, f in vars(hookspecs).items()
                                     if hasattr(f, f"{hookspecs.PROJECT}_spec"))}


def hook_sort(name: str) -> str:
    """``registration`` (``register_*``: called once when a run or command starts),
    ``veto`` (first result wins: ``override_command``) or ``observer`` (``on_*``)."""
    if name.startswith("register_"):
        return "registration"
    spec = getattr(hookspecs, name, None)
    opts = getattr(spec, f"{hookspecs.PROJECT}_spec", None) or {}
    return "veto" if opts.get("firstresult") else "observer"


@dataclass(frozen=True)
class PluginHooks:
    """One loaded plugin and the hooks it implements, by sort.

    A plugin with observer or veto hooks takes part in every run, whatever the config selects
    (an e-stop that vetoes every command), unlike the components it registers, which act only
    when a config names them; listings show both so such a plugin is never invisible.
    """

    name: str
    #: the distribution and version it came from; None for a plugin registered in code
    distribution: str | None
    version: str | None
    registration: tuple[str, ...] = ()
    observer: tuple[str, ...] = ()
    veto: tuple[str, ...] = ()

    @property
    def runtime(self) -> tuple[str, ...]:
        """The hooks called in every run: observers, then vetoes."""
        return self.observer + self.veto

    @property
    def hooks(self) -> tuple[str, ...]:
        return self.registration + self.observer + self.veto


def plugin_hooks(pm: pluggy.PluginManager) -> list[PluginHooks]:
    """Every plugin registered with ``pm`` (loaded ones: disabled plugins are not), by name,
    with its distribution where known and the hooks it implements in hookspec order."""
    dists = getattr(pm, "distributions", {})
    out = []
    for name, plugin in pm.list_name_plugin():
        if plugin is None:  # a blocked (disabled) name
            continue
        names = sorted((c.name for c in pm.get_hookcallers(plugin) or ()),
                       key=lambda n: (_HOOK_ORDER.get(n, len(_HOOK_ORDER)), n))
        by_sort: dict[str, list[str]] = {s: [] for s in HOOK_SORTS}
        for hook in names:
            by_sort[hook_sort(hook)].append(hook)
        dist, version = dists.get(name, (None, None))
        out.append(PluginHooks(name, dist, version,
                               **{s: tuple(hooks) for s, hooks in by_sort.items()}))
    return sorted(out, key=lambda p: p.name)
