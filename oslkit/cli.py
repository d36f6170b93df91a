"""Subcommands of ``python -m oslkit``: built-in ones and those plugins register."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, TextIO

from .app import CONFIG_MODULE
from .errors import OslkitError
from .plugins import DISABLE_ENV, make_plugin_manager
from .registry import REGISTRABLE_KINDS, Registry
from .searchpath import BUILTIN as BUILTIN_CONFIG, ConfigDir, config_dirs

__all__ = ["is_command", "run_command"]


def plugins_command(argv: list[str]) -> int:
    """List every installed plugin, its distribution and version, what it registers, and the
    config folders on the search path with the experiments and options each brings."""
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
    dirs = config_dirs(pm, CONFIG_MODULE)
    for folder in dirs:
        configs = [c for c in folder.configs if not args.kind or c.rsplit("/", 1)[0] == args.kind]
        if folder.plugin != BUILTIN_CONFIG and configs:
            by_plugin.setdefault(folder.plugin, []).extend(f"config: {c}" for c in configs)
    out = sys.stdout
    out.write("Installed oslkit plugins (entry-point group 'oslkit'):\n\n")
    rows = []
    for plugin in sorted(by_plugin):
        dist, version = pm.distributions.get(plugin, ("(registered in code)", ""))
        rows.append((plugin, f"{dist} {version}".strip(), ", ".join(by_plugin[plugin])))
    for plugin, (dist, version) in sorted(pm.disabled.items()):  # OSLKIT_DISABLE_PLUGINS
        rows.append((plugin, f"{dist} {version}", f"disabled ({DISABLE_ENV})"))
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
    if not args.kind:
        _write_config_folders(out, dirs)
    return 0


def _write_config_folders(out: TextIO, dirs: list[ConfigDir]) -> None:
    """The config search path, in order, and what each plugin's folder provides."""
    out.write("\nConfig folders, searched in this order (+experiment=NAME, GROUP=NAME):\n")
    who = {d.entry: "oslkit's own" if d.plugin == BUILTIN_CONFIG else f"plugin {d.plugin}"
           for d in dirs}
    w1, w2 = max(map(len, who)), max(map(len, who.values()))
    for i, folder in enumerate(dirs, 1):
        out.write(f"  {i}. {folder.entry:<{w1}}  {who[folder.entry]:<{w2}}  {folder.location}\n")
        if folder.plugin == BUILTIN_CONFIG:
            continue
        for group in folder.groups:
            out.write(f"       {group}: {', '.join(folder.options(group))}\n")


def report_command(argv: list[str]) -> int:
    """Rebuild the report of a run or sweep folder (oslkit.report)."""
    from .report.command import main

    return main(argv)


def reproduce_command(argv: list[str]) -> int:
    """Run the paper's Tables 2-6 as one multirun, then its report (oslkit.reproduce)."""
    from .reproduce import main

    return main(argv)


BUILTIN: dict[str, tuple[Callable[[list[str]], int], str]] = {
    "plugins": (plugins_command, "list installed plugins and what they register"),
    "report": (report_command, "write report.md and report.html of a run or sweep folder"),
    "reproduce": (reproduce_command, "run the paper's Tables 2-6 (or some rows) and report them"),
}


def commands_help(registry: Registry) -> str:
    """The subcommands (built-in and the plugins'), a line each, for ``python -m oslkit --help``:
    Hydra's own help lists config groups only, so without this ``reproduce`` and the plugins'
    commands could not be found from the command line."""
    commands = {name: help for name, (_, help) in BUILTIN.items()}
    for name, c in registry.commands.items():
        commands.setdefault(name, c.help)
    width = max(len(name) for name in commands)
    lines = [f"  python -m oslkit {name:<{width}}  {help}" for name, help in sorted(commands.items())]
    return ("== Commands ==\n" + "\n".join(lines) + "\n(each takes --help)\n\n"
            "== Runs ==\n  python -m oslkit [--multirun] [group=option …] [key=value …]\n\n")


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
        # a built-in command wins over a plugin's of the same name: it needs no plugin loaded
        commands = BUILTIN if name in BUILTIN else {**_plugin_commands(), **BUILTIN}
        return commands[name][0](argv)
    except OslkitError as exc:
        sys.stderr.write(f"oslkit {name}: error: {exc}\n")
        return exc.exit_status
