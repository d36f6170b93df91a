"""The config search path: oslkit's own ``oslkit.conf`` first, then the folders plugins register.

A distribution ships experiments and option presets as package data and announces the folder
through the ``register_config_dirs`` hook; oslkit adds every such folder to Hydra's search path
(one ``hydra.searchpath`` override, after any the user gave) in :func:`oslkit.app.compose`, in
the pre-run checks and in the Hydra run itself, so ``+experiment=<name>`` finds it after
``pip install`` with no ``--config-dir``. Hydra takes the first file of a name along the path
and says nothing about the others, so two folders holding one name is an error here instead.
"""

from __future__ import annotations

import importlib.resources as resources
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import pluggy

from .errors import PluginError

__all__ = ["BUILTIN", "ConfigDir", "SEARCHPATH_KEY", "builtin_config_dir", "config_dirs",
           "with_search_path"]

log = logging.getLogger(__name__)

#: the plugin name under which oslkit's own config folder is listed
BUILTIN = "oslkit"
SEARCHPATH_KEY = "hydra.searchpath"
_PKG, _FILE = "pkg://", "file://"


@dataclass(frozen=True)
class ConfigDir:
    """One config folder on the search path and the config files it holds."""

    plugin: str
    #: the Hydra search-path entry: ``pkg://package`` or ``file:///absolute/folder``
    entry: str
    #: where the files are, for people (a folder, or a location inside an archive)
    location: str
    #: config names without ``.yaml``: ``experiment/gaussian_zigzag``, ``policy/zigzag_wide``
    configs: tuple[str, ...]

    def options(self, group: str) -> list[str]:
        """The names this folder provides in ``group`` (``experiment`` → ``gaussian_zigzag``)."""
        return [c.rsplit("/", 1)[1] for c in self.configs if c.rsplit("/", 1)[0] == group]

    @property
    def groups(self) -> list[str]:
        return sorted({c.rsplit("/", 1)[0] for c in self.configs if "/" in c})


def _walk(folder: Any, prefix: str = "") -> Iterator[str]:
    """Config names under a folder (a Path or an importlib Traversable), sorted."""
    for item in sorted(folder.iterdir(), key=lambda f: f.name):
        if item.is_dir() and not item.name.startswith((".", "__")):
            yield from _walk(item, f"{prefix}{item.name}/")
        elif item.name.endswith(".yaml") and item.is_file():
            yield prefix + item.name[: -len(".yaml")]


def _resolve(plugin: str, where: Any) -> tuple[str, str, Any]:
    """(search-path entry, location, folder) of what a plugin registered; PluginError if none."""
    what = f"plugin {plugin!r}: register_config_dirs"
    if isinstance(where, str) and where.startswith(_PKG):
        package = where[len(_PKG):].replace("/", ".").strip(".")
        try:
            folder = resources.files(package)
        except (ModuleNotFoundError, TypeError, ValueError) as exc:
            raise PluginError(f"{what}: the config package {package!r} cannot be imported "
                              f"({exc}); is it installed as part of the distribution?") from None
        if not folder.joinpath("__init__.py").is_file():
            raise PluginError(f"{what}: {package!r} is not a regular package; Hydra reads "
                              f"pkg:// folders only with an __init__.py in them")
        return f"{_PKG}{package}", str(folder), folder
    if isinstance(where, str) and where.startswith(_FILE):
        where = where[len(_FILE):]
    if not isinstance(where, (str, os.PathLike)):
        raise PluginError(f"{what}: expected 'pkg://<package>' or a folder path, got {where!r}")
    path = Path(where)
    if not path.is_absolute():
        raise PluginError(f"{what}: the config folder {str(path)!r} is relative; register an "
                          f"absolute path (Path(__file__).parent / 'conf') or 'pkg://<package>'")
    if not path.is_dir():
        raise PluginError(f"{what}: the config folder {str(path)!r} does not exist")
    return f"{_FILE}{path}", str(path), path


def builtin_config_dir(module: str) -> ConfigDir:
    """oslkit's own config folder (the package ``module``)."""
    folder = resources.files(module)
    return ConfigDir(BUILTIN, f"{_PKG}{module}", str(folder), tuple(_walk(folder)))


def config_dirs(pm: pluggy.PluginManager, builtin_module: str) -> list[ConfigDir]:
    """oslkit's config folder, then every folder a plugin registers (by plugin name).

    Raises:
        PluginError: a registered folder does not exist or is not a folder Hydra can read, or
            a config name is in two folders (naming both plugins and the file).
    """
    found = [builtin_config_dir(builtin_module)]
    impls = sorted(pm.hook.register_config_dirs.get_hookimpls(), key=lambda i: i.plugin_name)
    for impl in impls:
        registered: list[Any] = []
        impl.function(register=registered.append)
        for where in registered:
            entry, location, folder = _resolve(impl.plugin_name, where)
            if any(d.entry == entry for d in found):
                continue  # one folder registered twice holds no clash with itself
            found.append(ConfigDir(impl.plugin_name, entry, location, tuple(_walk(folder))))
            if not found[-1].configs:
                log.warning("plugin %r registered the config folder %s, which holds no .yaml "
                            "file; are the files listed as package data?", impl.plugin_name,
                            location)
    _check_clashes(found)
    for d in found[1:]:
        log.debug("config folder %s from plugin %s: %s", d.entry, d.plugin, ", ".join(d.configs))
    return found


def _check_clashes(dirs: Sequence[ConfigDir]) -> None:
    owner: dict[str, ConfigDir] = {}
    for d in dirs:
        for name in d.configs:
            first = owner.setdefault(name, d)
            if first is d:
                continue
            by = "oslkit's own config" if first.plugin == BUILTIN else f"plugin {first.plugin!r}"
            raise PluginError(
                f"config '{name}.yaml' is provided by both {by} ({first.location}) and plugin "
                f"{d.plugin!r} ({d.location}); Hydra would silently use the first. Uninstall "
                f"one of them, or ask one author to rename theirs.")


def _quote(value: str) -> str:
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def with_search_path(overrides: Sequence[str], dirs: Sequence[ConfigDir],
                     first: Sequence[str] = ()) -> list[str]:
    """``overrides`` with one ``hydra.searchpath`` override: ``first`` (e.g. a ``--config-dir``
    folder), then the entries of the user's own ``hydra.searchpath=[…]``, then the plugins'
    folders. Hydra reads only one such override, so the user's is merged, not overridden; the
    built-in folder is Hydra's primary config path already and is not repeated."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    user = [o for o in overrides if _key(o) == SEARCHPATH_KEY]
    rest = [o for o in overrides if _key(o) != SEARCHPATH_KEY]
    entries = list(first)
    for o in user:
        value = OverridesParser.create().parse_override(o).value()
        entries += [str(v) for v in value] if isinstance(value, list) else [str(value)]
    entries += [d.entry for d in dirs if d.plugin != BUILTIN and d.entry not in entries]
    if not entries:
        return rest
    return [f"{SEARCHPATH_KEY}=[{','.join(_quote(e) for e in entries)}]", *rest]
