"""Subcommands of ``python -m oslkit``: built-in ones and those plugins register."""

from __future__ import annotations

import argparse
import sys
from typing import Callable

from .errors import OslkitError
from .plugins import make_plugin_manager
from .registry import REGISTRABLE_KINDS, Registry

__all__ = ["is_command", "run_command"]


def plugins_command(argv: list[str]) -> int:
    """List every installed plugin, its distribution and version, and what it registers."""
    parser = argparse.ArgumentParser(prog="python -m oslkit plugins",
                                     description="List installed oslkit plugins.")
    parser.add_argument("--kind", choices=sorted(REGISTRABLE_KINDS), help="only this kind")
    args = parser.parse_args(argv)
    pm = make_plugin_manager()
    registry = Registry.from_plugin_manager(pm)
    by_plugin: dict[str, list[str]] = {}
    for kind in REGISTRABLE_KINDS:
        if args.kind and kind != args.kind:
            continue
        for reg in registry.entries(kind):
            by_plugin.setdefault(reg.plugin, []).append(f"{kind}: {reg.name}")
    for cmd in registry.commands.values():
        if not args.kind:
            by_plugin.setdefault(cmd.plugin, []).append(f"command: {cmd.name}")
    out = sys.stdout
    out.write("Installed oslkit plugins (entry-point group 'oslkit'):\n\n")
    rows = []
    for plugin in sorted(by_plugin):
        dist, version = pm.distributions.get(plugin, ("(registered in code)", ""))
        rows.append((plugin, f"{dist} {version}".strip(), ", ".join(by_plugin[plugin])))
    w1 = max([len(r[0]) for r in rows] + [6])
    w2 = max([len(r[1]) for r in rows] + [12])
    out.write(f"{'plugin':<{w1}}  {'distribution':<{w2}}  registers\n")
    out.write(f"{'-' * w1}  {'-' * w2}  {'-' * 9}\n")
    for plugin, dist, provides in rows:
        out.write(f"{plugin:<{w1}}  {dist:<{w2}}  {provides}\n")
    out.write("\nBy kind:\n")
    for kind in REGISTRABLE_KINDS:
        if args.kind and kind != args.kind:
            continue
        out.write(f"  {kind:<13} {', '.join(registry.names(kind)) or '(none)'}\n")
    return 0


BUILTIN: dict[str, tuple[Callable[[list[str]], int], str]] = {
    "plugins": (plugins_command, "list installed plugins and what they register"),
}


def _plugin_commands() -> dict[str, tuple[Callable[[list[str]], int], str]]:
    registry = Registry.from_plugin_manager(make_plugin_manager())
    return {name: (c.main, c.help) for name, c in registry.commands.items()}


def is_command(word: str) -> bool:
    if word in BUILTIN:
        return True
    if "=" in word or word.startswith("-"):
        return False
    try:
        return word in _plugin_commands()
    except OslkitError:
        return False


def run_command(name: str, argv: list[str]) -> int:
    try:
        commands = {**_plugin_commands(), **BUILTIN}
        return commands[name][0](argv)
    except OslkitError as exc:
        sys.stderr.write(f"oslkit {name}: error: {exc}\n")
        return exc.exit_status
