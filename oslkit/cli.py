"""Subcommands of ``python -m oslkit``: built-in ones and those plugins register."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, TextIO

from .app import CONFIG_MODULE
from .errors import OslkitError
from .plugins import (DISABLE_ENV, HOOK_SORTS, PluginHooks, PluginManager,
                      make_plugin_manager, plugin_hooks)
from .registry import REGISTRABLE_KINDS, Registry
from .searchpath import BUILTIN as BUILTIN_CONFIG, ConfigDir, config_dirs

__all__ = ["is_command", "run_command", "write_plugins"]


def plugins_command(argv: list[str], pm: PluginManager | None = None,
                    out: TextIO | None = None) -> int:
    """List every loaded plugin, its distribution and version, what it registers, the hooks it
    implements (observers and vetoes act in every run), and the config folders on the search
    path with the experiments and options each brings."""
    parser = argparse.ArgumentParser(prog="python -m oslkit plugins",
                                     description="List installed oslkit plugins.")
    parser.add_argument("--kind", choices=sorted(REGISTRABLE_KINDS), help="only this kind")
    args = parser.parse_args(argv)
    write_plugins(pm if pm is not None else make_plugin_manager(),
                  out if out is not None else sys.stdout, kind=args.kind)
    return 0


def write_plugins(pm: PluginManager, out: TextIO, kind: str | None = None) -> None:
    """The listing of ``python -m oslkit plugins`` (``kind``: only the plugins and components
    of that kind)."""
    registry = Registry.from_plugin_manager(pm)
    dirs = config_dirs(pm, CONFIG_MODULE)
    hooks = {p.name: p for p in plugin_hooks(pm)}
    out.write("Installed oslkit plugins (entry-point group 'oslkit'):\n\n")
    _write_table(out, _plugin_rows(pm, _provided(registry, dirs, kind), hooks, kind))
    if not kind:
        _write_hooks(out, list(hooks.values()))
    out.write("\nBy kind:\n")
    for k in REGISTRABLE_KINDS:
        if not kind or k == kind:
            out.write(f"  {k:<13} {', '.join(registry.names(k)) or '(none)'}\n")
    if not kind:
        _write_config_folders(out, dirs)


def _provided(registry: Registry, dirs: list[ConfigDir], kind: str | None) -> dict[str, list[str]]:
    """What each plugin registers ("policy: moth", "command: memory", "config: experiment/x")."""
    by_plugin: dict[str, list[str]] = {}
    for k in REGISTRABLE_KINDS:
        if kind and k != kind:
            continue
        for reg in registry.entries(k):
            by_plugin.setdefault(reg.plugin, []).append(f"{k}: {reg.name}")
    for cmd in registry.commands.values():
        if not kind:
            by_plugin.setdefault(cmd.plugin, []).append(f"command: {cmd.name}")
    for folder in dirs:
        configs = [c for c in folder.configs if not kind or c.rsplit("/", 1)[0] == kind]
        if folder.plugin != BUILTIN_CONFIG and configs:
            by_plugin.setdefault(folder.plugin, []).extend(f"config: {c}" for c in configs)
    return by_plugin


def _runtime_cell(plugin: PluginHooks) -> str:
    """"in every run: on_run_start, override_command (veto)", or "" for a plugin without
    observer or veto hooks."""
    if not plugin.runtime:
        return ""
    return "in every run: " + ", ".join([*plugin.observer, *(f"{h} (veto)" for h in plugin.veto)])


def _plugin_rows(pm: PluginManager, provides: dict[str, list[str]],
                 hooks: dict[str, PluginHooks], kind: str | None) -> list[tuple[str, str, str]]:
    """(plugin, distribution, what it does) per loaded plugin, then the disabled ones.

    Every loaded plugin gets a row, also one that registers nothing: a plugin with only
    observer or veto hooks (an e-stop) still changes every run, and must not be hidden.
    With ``kind``, only the plugins that register something of that kind.
    """
    rows = []
    for name in sorted(set(provides) | (set() if kind else set(hooks))):
        plugin = hooks.get(name)
        dist = (f"{plugin.distribution} {plugin.version}" if plugin and plugin.distribution
                else "(registered in code)")
        cells = [", ".join(provides.get(name, []))]
        if plugin is not None and not kind:
            cells.append(_runtime_cell(plugin))
        what = "; ".join(c for c in cells if c) or (
            "(registers nothing)" if plugin and plugin.registration else "(implements no hooks)")
        rows.append((name, dist, what))
    for name, (dist, version) in sorted(pm.disabled.items()):  # OSLKIT_DISABLE_PLUGINS
        rows.append((name, f"{dist} {version}", f"disabled ({DISABLE_ENV})"))
    return rows


def _write_table(out: TextIO, rows: list[tuple[str, str, str]]) -> None:
    w1 = max([len(r[0]) for r in rows] + [6])
    w2 = max([len(r[1]) for r in rows] + [12])
    head = "registers; hooks called in every run"
    out.write(f"{'plugin':<{w1}}  {'distribution':<{w2}}  {head}\n")
    out.write(f"{'-' * w1}  {'-' * w2}  {'-' * len(head)}\n")
    for plugin, dist, provides in rows:
        out.write(f"{plugin:<{w1}}  {dist:<{w2}}  {provides}\n")


def _write_hooks(out: TextIO, plugins: list[PluginHooks]) -> None:
    """Each loaded plugin's hooks by sort; the observers and vetoes are called in every run."""
    out.write("\nHooks each plugin implements (registration: called once as a run or command "
              "starts;\nobserver and veto: called in every run, whatever the config selects; "
              "a veto may replace any command):\n")
    width = max([len(p.name) for p in plugins] + [6]) + 1
    for plugin in plugins:
        parts = [f"{sort}: {', '.join(getattr(plugin, sort))}" for sort in HOOK_SORTS
                 if getattr(plugin, sort)]
        out.write(f"  {plugin.name + ':':<{width}}  {'; '.join(parts) or '(none)'}\n")
    active = [p.name for p in plugins if p.runtime]
    out.write(f"  In every run: {', '.join(active)}\n" if active else
              "  No loaded plugin implements an observer or veto hook.\n")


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
