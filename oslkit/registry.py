"""The registry of components, filled by the plugins' registration hooks.

Each registration hook implementation is called on its own with a ``register`` callable bound
to that plugin, so the registry knows which plugin (and distribution) provided every name. That
is what lets a duplicate-name error name both plugins and ``python -m oslkit plugins`` say who
provides what.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Callable

import pluggy

from .errors import DuplicateComponentError, PluginError, UnknownComponentError
from .kinds import KINDS, kind as kind_row

__all__ = ["Registration", "Registry", "REGISTRABLE_KINDS", "hook_name"]

#: Kinds a plugin can register, with their interfaces: the rows of the kinds table.
REGISTRABLE_KINDS: dict[str, type] = {k.name: k.interface for k in KINDS}

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def hook_name(kind: str) -> str:
    """The registration hook of a kind: ``policy`` → ``register_policies``."""
    return kind_row(kind).hook


@dataclass(frozen=True)
class Registration:
    """One registered component: its kind, name, class and where it came from."""

    kind: str
    name: str
    cls: type
    plugin: str
    distribution: str | None = None
    version: str | None = None

    @property
    def origin(self) -> str:
        if self.distribution:
            return f"plugin {self.plugin!r} ({self.distribution} {self.version})"
        return f"plugin {self.plugin!r}"


@dataclass(frozen=True)
class CommandRegistration:
    name: str
    main: Callable[[list[str]], int]
    help: str
    plugin: str


class Registry:
    """Components by kind and name. Build one with :meth:`from_plugin_manager`."""

    def __init__(self) -> None:
        self._entries: dict[str, dict[str, Registration]] = {k: {} for k in REGISTRABLE_KINDS}
        self.commands: dict[str, CommandRegistration] = {}

    # ----------------------------------------------------------------- filling
    def add(self, kind: str, name: str, cls: type, *, plugin: str = "<direct>",
            distribution: str | None = None, version: str | None = None) -> Registration:
        """Register ``cls`` as ``name`` of ``kind``, checking what a plugin author can get wrong."""
        if kind not in self._entries:
            raise PluginError(f"{plugin}: unknown kind {kind!r}; kinds are {sorted(self._entries)}")
        where = f"{plugin}: {hook_name(kind)}"
        if not isinstance(name, str) or not _NAME.match(name):
            raise PluginError(f"{where}: name {name!r} is not allowed; use lower-case letters, "
                              "digits and underscores, starting with a letter")
        base = REGISTRABLE_KINDS[kind]
        if not (isinstance(cls, type) and issubclass(cls, base)):
            raise PluginError(f"{where}: {name!r} must be a subclass of {base.__module__}."
                              f"{base.__qualname__}, got {cls!r}")
        if getattr(cls, "__abstractmethods__", None):
            missing = ", ".join(sorted(cls.__abstractmethods__))
            raise PluginError(f"{where}: {cls.__qualname__} ({name!r}) does not implement {missing}")
        if not dataclasses.is_dataclass(cls.Config):
            raise PluginError(f"{where}: {cls.__qualname__}.Config must be a dataclass")
        for f in dataclasses.fields(cls.Config):
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise PluginError(f"{where}: {cls.__qualname__}.Config.{f.name} needs a default")
            if f.name == "name":
                raise PluginError(f"{where}: {cls.__qualname__}.Config may not have a field "
                                  "'name' (oslkit uses it to select the component)")
        existing = self._entries[kind].get(name)
        if existing is not None:
            raise DuplicateComponentError(
                f"{kind} {name!r} is registered twice: by {existing.origin} and by "
                f"plugin {plugin!r}" + (f" ({distribution} {version})" if distribution else "")
                + ". Uninstall one of them, or ask one author to rename theirs.")
        reg = Registration(kind, name, cls, plugin, distribution, version)
        self._entries[kind][name] = reg
        return reg

    @classmethod
    def from_plugin_manager(cls, pm: pluggy.PluginManager) -> "Registry":
        """Call every registration hook implementation, one plugin at a time."""
        registry = cls()
        dists = getattr(pm, "distributions", {})
        for kind in REGISTRABLE_KINDS:
            caller = getattr(pm.hook, hook_name(kind))
            for impl in caller.get_hookimpls():
                dist, version = dists.get(impl.plugin_name, (None, None))

                def register(name: str, component: type, *, _kind=kind, _impl=impl,
                             _dist=dist, _version=version) -> None:
                    registry.add(_kind, name, component, plugin=_impl.plugin_name,
                                 distribution=_dist, version=_version)

                impl.function(register=register)
        for impl in pm.hook.register_commands.get_hookimpls():
            def register_command(name: str, main: Callable[[list[str]], int], help: str = "",
                                 *, _impl=impl) -> None:
                if name in registry.commands:
                    raise DuplicateComponentError(
                        f"command {name!r} is registered by both plugin "
                        f"{registry.commands[name].plugin!r} and plugin {_impl.plugin_name!r}")
                registry.commands[name] = CommandRegistration(name, main, help, _impl.plugin_name)

            impl.function(register=register_command)
        return registry

    # ----------------------------------------------------------------- lookup
    def names(self, kind: str) -> list[str]:
        return sorted(self._entries[kind])

    def entries(self, kind: str) -> list[Registration]:
        return [self._entries[kind][n] for n in self.names(kind)]

    def get(self, kind: str, name: str) -> Registration:
        """The registration of ``name``; an unknown name raises an error listing what exists."""
        try:
            return self._entries[kind][name]
        except KeyError:
            installed = ", ".join(self.names(kind)) or "(none)"
            raise UnknownComponentError(
                f"no {kind} named {name!r} is installed. Installed {kind} options: {installed}. "
                f"Run `python -m oslkit plugins` to see which plugin provides each.") from None
