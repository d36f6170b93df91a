"""The command line: ``python -m oslkit [overrides…]`` (a Hydra run) and subcommands.

Startup order: load the plugins (entry points), put every component's schema into Hydra's
ConfigStore, compose the config once ourselves to report mistakes clearly (unknown option,
misspelt key, wrong type, bad value) *before* Hydra creates an output folder, then hand over to
Hydra, which runs the task (``task=evaluate`` by default) once, or once per sweep point.
"""

from __future__ import annotations

import difflib
import importlib.util
import logging
import os
import signal
import sys
import threading
import warnings
from pathlib import Path
from typing import Any, NoReturn, Sequence

import hydra
from hydra import compose as hydra_compose
from hydra import initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import (CompactHydraException, ConfigCompositionException,
                          MissingConfigException, OverrideParseException)
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import (ConfigAttributeError, ConfigKeyError, OmegaConfBaseException,
                             ValidationError)

from . import provenance
from .config import component_config, store_configs
from .errors import OslkitError, Terminated
from .plugins import PluginManager, make_plugin_manager
from .registry import Registry
from .searchpath import SEARCHPATH_KEY, ConfigDir, config_dirs, with_search_path

__all__ = ["compose", "main"]

log = logging.getLogger("oslkit")

# conf/hydra/launcher/*.yaml are complete launcher configs named like the plugins' own schemas,
# which Hydra 1.3 merges them with (a check of every key and type) and warns that it will stop
# doing so; the configs work without the merge as well
warnings.filterwarnings("ignore", message=r"\s*'hydra/launcher/\w+' is validated against "
                        r"ConfigStore schema with the same name", category=UserWarning)

CONFIG_MODULE = "oslkit.conf"
CONFIG_NAME = "config"

# Hydra flags that take a value, and flags after which we let Hydra do everything itself.
_FLAGS_WITH_VALUE = {"--cfg", "-c", "--package", "-p", "--info", "-i", "--config-path", "-cp",
                     "--config-name", "-cn", "--config-dir", "-cd", "--experimental-rerun",
                     "--shell-completion", "-sc"}
_HANDS_OFF = {"--help", "-h", "--hydra-help", "--info", "-i", "--shell-completion", "-sc",
              "--config-path", "-cp", "--config-name", "-cn", "--experimental-rerun", "--version"}
_CONFIG_DIR = {"--config-dir", "-cd"}
#: flags with which Hydra prints the config instead of running the job
_PRINT_ONLY = {"--cfg", "-c"}


def _load(pm: PluginManager | None = None) -> tuple[PluginManager, Registry, list[ConfigDir]]:
    """The plugins, their components (also put into Hydra's ConfigStore) and the config
    search path: oslkit's own folder, then the plugins' (see :mod:`oslkit.searchpath`)."""
    pm = pm if pm is not None else make_plugin_manager()
    registry = Registry.from_plugin_manager(pm)
    store_configs(registry)
    return pm, registry, config_dirs(pm, CONFIG_MODULE)


def compose(overrides: Sequence[str] = (), pm: PluginManager | None = None) -> DictConfig:
    """Compose a run config from overrides, as the command line would (Python API); plugins'
    config folders are on the search path, so ``+experiment=<a plugin's experiment>`` works."""
    pm, registry, dirs = _load(pm)
    cfg = _compose(with_search_path(list(overrides), dirs))
    _validate(cfg, registry, pm)
    return cfg


def _compose(overrides: list[str], hydra_config: bool = False) -> DictConfig:
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base=None):
        return hydra_compose(config_name=CONFIG_NAME, overrides=overrides,
                             return_hydra_config=hydra_config)


def _validate(cfg: DictConfig, registry: Registry, pm: PluginManager | None = None, *,
              dependencies: bool = True) -> None:
    """Everything that can be checked without running: component configs, the libraries the
    chosen components declare (unless ``dependencies`` is false) and the start poses."""
    from .extras import MissingDependencyError
    from .session import Session

    try:
        with Session(cfg, run_dir=None, pm=pm, registry=registry) as session:
            session.check_starts()
    except MissingDependencyError:
        if dependencies:
            raise


# ----------------------------------------------------------------------------- errors
#: at most this many sweep points are composed and checked before a multirun starts
MAX_CHECKED_POINTS = 64


def _sweep_points(overrides: list[str]) -> list[list[str]]:
    """Override lists to check before a (multi)run: the first job's, then one per further value
    of each sweep with the others at their first value — linear in the number of values, not
    the size of the product, so a bad value anywhere in a sweep is reported before Hydra starts."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    values: list[list[str]] = []
    for o in parsed:
        if o.is_sweep_override():
            key = o.get_key_element()
            values.append([f"{key}={v}" for v in o.sweep_string_iterator()])
        else:
            values.append([o.input_line])
    first = [v[0] for v in values]
    points = [first]
    for i, options in enumerate(values):
        for option in options[1:]:
            if len(points) >= MAX_CHECKED_POINTS:
                return points
            points.append(first[:i] + [option] + first[i + 1:])
    return points


def _key_of(exc: BaseException) -> str | None:
    while exc is not None:
        if isinstance(exc, OmegaConfBaseException) and getattr(exc, "full_key", None):
            return str(exc.full_key)
        exc = exc.__cause__ or exc.__context__  # type: ignore[assignment]
    return None


def _allowed_keys(overrides: list[str], key: str) -> tuple[str, list[str]]:
    """(parent path, keys allowed there), composing without the override that names ``key``."""
    parent = key.rsplit(".", 1)[0] if "." in key else ""
    def names_key(o: str) -> bool:
        k = o.lstrip("+~").split("=", 1)[0]
        return k == key or k.startswith(key + ".")

    rest = [o for o in overrides if not names_key(o)]
    try:
        cfg = _compose(rest)
    except Exception:
        return parent, []
    node = OmegaConf.select(cfg, parent) if parent else cfg
    return parent, sorted(node.keys()) if isinstance(node, DictConfig) else []


def explain(exc: BaseException, overrides: list[str]) -> str:
    """A one-paragraph message for a config composition failure."""
    own = _own_error(exc)
    if own is not None:  # raised by one of our resolvers: its message says it all
        return str(own)
    root = exc
    while root.__cause__ is not None and not isinstance(root, OmegaConfBaseException):
        root = root.__cause__
    if isinstance(exc, MissingConfigException) or (
            isinstance(exc, ConfigCompositionException) and "Could not find" in str(exc)):
        return _missing_option(str(exc))
    if isinstance(exc, OverrideParseException):
        return f"could not parse the command-line overrides: {exc}"
    key = _key_of(exc)
    if isinstance(root, (ConfigKeyError, ConfigAttributeError)) and key:
        parent, allowed = _allowed_keys(overrides, key)
        name = key.rsplit(".", 1)[-1]
        close = difflib.get_close_matches(name, allowed, n=1)
        hint = f" Did you mean '{(parent + '.' if parent else '') + close[0]}'?" if close else ""
        where = f"'{parent}'" if parent else "the top level"
        return (f"unknown config key '{key}'.{hint} Allowed keys at {where}: "
                f"{', '.join(allowed) if allowed else '(none)'}")
    if isinstance(root, ValidationError) and key:
        first = str(root).splitlines()[0]
        return f"invalid value for '{key}': {first}"
    text = str(exc).strip()
    cause = str(root).strip() if root is not exc else ""
    return text + (f"\n{cause}" if cause and cause not in text else "")


def _own_error(exc: BaseException) -> OslkitError | None:
    """An OslkitError that caused ``exc`` (an interpolation resolver's, e.g. an arena file
    that is missing), or None."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OslkitError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__  # type: ignore[assignment]
    return None


def _missing_option(text: str) -> str:
    """Hydra's 'Could not find' message, without the search-path listing, as one sentence."""
    import re

    lines = [ln.strip() for ln in text.splitlines()]
    if "Config search path:" in lines:
        lines = lines[: lines.index("Config search path:")]
    m = re.search(r"Could not find '([^']+)'", text)
    options = [ln for ln in lines[lines.index(next(
        (ln for ln in lines if ln.startswith("Available options")), lines[-1])) + 1:] if ln]
    if m and "/" in m.group(1):
        group, name = m.group(1).rsplit("/", 1)
        if group == "hydra/launcher":
            if name in LAUNCHER_PLUGINS:
                return _launcher_missing(name, LAUNCHER_PLUGINS[name])
            return (f"there is no hydra/launcher named '{name}'. Available: "
                    f"{', '.join(options) if options else 'basic'} (joblib, ray, submitit_local "
                    f"and submitit_slurm come with pip install 'oslkit[{CLUSTER_EXTRA}]')")
        installed = ", ".join(options) if options else "(none)"
        return (f"there is no {group} named '{name}'. Available {group} options: {installed}."
                + (" Run `python -m oslkit plugins` to see which plugin provides each."
                   if group != "experiment" else ""))
    return " ".join(ln for ln in lines if ln)


#: the launchers of Hydra's launcher plugins that the ``cluster`` extra installs: option name →
#: (the plugin's package on PyPI, its module under ``hydra_plugins``)
LAUNCHER_PLUGINS: dict[str, tuple[str, str]] = {
    "joblib": ("hydra-joblib-launcher", "hydra_plugins.hydra_joblib_launcher"),
    "ray": ("hydra-ray-launcher", "hydra_plugins.hydra_ray_launcher"),
    "ray_aws": ("hydra-ray-launcher", "hydra_plugins.hydra_ray_launcher"),
    "submitit_local": ("hydra-submitit-launcher", "hydra_plugins.hydra_submitit_launcher"),
    "submitit_slurm": ("hydra-submitit-launcher", "hydra_plugins.hydra_submitit_launcher"),
}
CLUSTER_EXTRA = "cluster"


def _launcher_missing(name: str, plugin: tuple[str, str]) -> str:
    return (f"hydra/launcher={name} needs Hydra's launcher plugin {plugin[0]}, which is not "
            f"installed: pip install 'oslkit[{CLUSTER_EXTRA}]'")


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _check_launcher(overrides: list[str]) -> str | None:
    """For a multirun: why the chosen launcher cannot start (its plugin is not installed: the
    configs under conf/hydra/launcher/ compose without it), or None."""
    cfg = _compose(overrides, hydra_config=True)
    target = str(OmegaConf.select(cfg, "hydra.launcher._target_", default="") or "")
    choice = str(OmegaConf.select(cfg, "hydra.runtime.choices", default={}).get(
        "hydra/launcher", "") or "")
    for name, plugin in LAUNCHER_PLUGINS.items():
        if target.startswith(plugin[1] + ".") and not _installed(plugin[1]):
            return _launcher_missing(choice or name, plugin)
    module = target.rsplit(".", 1)[0]
    if module and not _installed(module):
        return (f"hydra/launcher={choice or '?'} names the launcher {target}, whose module "
                f"{module} is not installed")
    return None


def _job_hint(point: list[str], overrides: list[str]) -> str:
    """For a sweep, say which job's overrides failed (the search path is not the user's)."""
    if point == overrides or not any("," in o for o in overrides if not _is_search_path(o)):
        return ""
    return f" (in the sweep job with: {' '.join(o for o in point if not _is_search_path(o))})"


def _is_search_path(override: str) -> bool:
    return override.split("=", 1)[0].lstrip("+~") == SEARCHPATH_KEY


def _fail(message: str, status: int = 2) -> int:
    """Print a user error the one way oslkit prints every one: ``oslkit: error: <message>`` on
    stderr, as the last line; returns the exit status to end with."""
    return _last_line(f"oslkit: error: {message}", status)


def _last_line(line: str, status: int) -> int:
    """Write ``line`` to stderr after whatever went to stdout before (so that a terminal shows
    it last); returns ``status``."""
    sys.stdout.flush()
    sys.stderr.write(line + "\n")
    sys.stderr.flush()
    return status


def _file_handlers(logger: logging.Logger) -> list[logging.FileHandler]:
    """The file handlers a record of ``logger`` reaches (in a run: Hydra's ``oslkit.log``)."""
    found: list[logging.FileHandler] = []
    current: logging.Logger | None = logger
    while current is not None:
        found += [h for h in current.handlers if isinstance(h, logging.FileHandler)]
        current = current.parent if current.propagate else None
    return found


def _log_to_files(message: str) -> None:
    """Record ``message`` as an ERROR in the run's log file only: the console gets the one
    ``oslkit: error:`` line instead, not a timestamped copy of it as well."""
    record = log.makeRecord(log.name, logging.ERROR, __file__, 0, "%s", (message,), None)
    for handler in _file_handlers(log):
        if record.levelno >= handler.level:
            handler.handle(record)


# ----------------------------------------------------------------------------- entry
def _terminated(signum: int, frame: object) -> None:
    raise Terminated()


def _raise_on_sigterm() -> Any:
    """Turn SIGTERM into :class:`~oslkit.errors.Terminated` for the job (the previous handler,
    or None where handlers cannot be set: not the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _terminated)


class JobFailed(CompactHydraException):
    """A sweep job that failed in a launcher's worker process (joblib, Ray, submitit).

    There the job raises this instead of exiting: ``sys.exit`` would kill a Ray worker (Ray
    then reports a crashed worker with a traceback and runs the job again, up to 3 times) and
    reach joblib and submitit as a bare exit status. Hydra records the job as failed; after the
    other jobs of the batch have run, the launching process prints the job's overrides and
    raises the error again — as a :class:`JobExit` (:meth:`__reduce__`), whose one line
    :func:`run_hydra` prints last, exiting with the job's status.

    Args:
        line: the line to print (``oslkit: error: … (outputs in …)``).
        exit_status: the status the launching process exits with (the error's).
    """

    def __init__(self, line: str, exit_status: int = 1) -> None:
        super().__init__(line)
        self.line = line
        self.exit_status = exit_status

    def __reduce__(self) -> tuple[type, tuple[str, int]]:
        # The job's result reaches the launching process pickled, and there it must not stay a
        # CompactHydraException: Hydra would print the line, then a hint to set
        # HYDRA_FULL_ERROR for a traceback that does not exist (below our line), and exit 1.
        # A SystemExit passes Hydra's error report untouched, on to run_hydra.
        return (JobExit, (self.line, self.exit_status))


class JobExit(SystemExit):
    """A :class:`JobFailed` as the launching process receives it (unpickled): :func:`run_hydra`
    prints ``line`` as the last line and exits with ``code``, the job's status."""

    def __init__(self, line: str, status: int = 1) -> None:
        super().__init__(status)
        self.line = line

    def __reduce__(self) -> tuple[type, tuple[str, int]]:
        return (JobExit, (self.line, int(self.code or 1)))


def _run_job(cfg: DictConfig, pm: PluginManager, registry: Registry,
             launcher_pid: int | None = None, launch: provenance.Launch | None = None) -> None:
    from .session import Session

    hydra_cfg = HydraConfig.get()
    run_dir = Path(hydra_cfg.runtime.output_dir)
    # a job in a launcher's worker process (not the process that started the run)
    in_worker = launcher_pid is not None and os.getpid() != launcher_pid
    # before anything can fail: an interrupted or failed run says what made it too
    recorder = provenance.start_run(run_dir, cfg, launch, list(hydra_cfg.overrides.task))
    session: Session | None = None
    error: OslkitError | None = None
    status = 0
    previous = _raise_on_sigterm()
    try:
        session = Session(cfg, run_dir=run_dir, pm=pm, registry=registry)
        if recorder is not None:  # completes the record once the components are built
            session.pm.register(recorder)
        task_cls, task_config = component_config(cfg.task, "task", "task", registry)
        status = task_cls(task_config).run(session)
    except OslkitError as exc:
        error = exc  # reported once the session is closed: what closing logs comes before it
    except KeyboardInterrupt as exc:
        log.warning("%s; outputs so far are in %s",
                    "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted",
                    run_dir)
        sys.exit(getattr(exc, "exit_status", 130))
    finally:
        if session is not None:
            if recorder is not None and session.pm.is_registered(recorder):
                session.pm.unregister(recorder)  # the plugin manager outlives a sweep's job
            session.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if error is not None:
        _job_failed(error, run_dir, in_worker, sweep=hydra_cfg.mode == RunMode.MULTIRUN)
    if status:
        if in_worker:
            raise JobFailed(f"oslkit: the job ended with status {status} (outputs in {run_dir})",
                            status)
        sys.exit(status)


def _job_failed(exc: OslkitError, run_dir: Path, in_worker: bool, sweep: bool) -> NoReturn:
    """End a job that stopped on a user error (a component's config rejected at build, a
    missing library, a service that failed mid-run): the message goes to the run's log, and to
    stderr as the last line, ``oslkit: error: …``, with the error's exit status — no traceback.
    A sweep's job also says which job it was: where its outputs are.

    In a launcher's worker process the job raises :class:`JobFailed` instead, whose one line
    the launching process prints after the batch (see there why it cannot exit)."""
    _log_to_files(str(exc))
    message = f"{exc} (outputs in {run_dir})" if sweep or in_worker else str(exc)
    if in_worker:
        raise JobFailed(f"oslkit: error: {message}", exc.exit_status)
    sys.exit(_fail(message, exc.exit_status))


def run_hydra(argv: list[str], pm: PluginManager | None = None) -> int:
    """Validate ``argv`` (overrides and Hydra flags), then run it through Hydra."""
    try:
        pm, registry, dirs = _load(pm)
    except OslkitError as exc:
        return _fail(str(exc))
    if not any(a.split("=", 1)[0] in _HANDS_OFF for a in argv):
        config_dir = _flag_value(argv, _CONFIG_DIR)
        # what -cd does for Hydra: one more search-path entry, before the plugins' folders
        first = [f"file://{Path(config_dir).resolve()}"] if config_dir else []
        overrides = with_search_path(_positional(argv), dirs, first)
        point = overrides
        try:
            for point in _sweep_points(overrides):
                # printing the config (--cfg) runs nothing: it needs no optional library
                _validate(_compose(point), registry, pm,
                          dependencies=not any(a in _PRINT_ONLY for a in argv))
            if any(a in _MULTIRUN_FLAGS or a.upper() == "HYDRA.MODE=MULTIRUN" for a in argv):
                point = overrides
                problem = _check_launcher(_sweep_points(overrides)[0])
                if problem:
                    return _fail(problem)
        except OslkitError as exc:
            return _fail(str(exc) + _job_hint(point, overrides))
        except (ConfigCompositionException, MissingConfigException, OverrideParseException,
                OmegaConfBaseException) as exc:
            message = explain(exc, point)
            if message.startswith(("hydra/launcher=", "there is no hydra/launcher")):
                return _fail(message)  # the same for every job of the sweep
            return _fail(message + _job_hint(point, overrides))
        finally:
            GlobalHydra.instance().clear()

    if any(a in ("--help", "-h") for a in argv):
        from .cli import commands_help

        sys.stdout.write(commands_help(registry))
        sys.stdout.flush()  # before Hydra's help, which it prints itself
    launcher_pid = os.getpid()  # travels with _entry to a launcher's worker processes

    # what started this run, for every job's provenance.json (also in a launcher's workers:
    # it travels with _entry, as launcher_pid does)
    launch = provenance.Launch.here(argv)

    @hydra.main(config_path=f"pkg://{CONFIG_MODULE}", config_name=CONFIG_NAME, version_base=None)
    def _entry(cfg: DictConfig) -> None:
        _run_job(cfg, pm, registry, launcher_pid, launch)

    saved = sys.argv
    sys.argv = [saved[0] if saved else "oslkit",
                *_with_overrides(_hydra_argv(argv, dirs), _sweep_provenance(argv))]
    try:
        with provenance.launching(launch):
            _entry()
    except JobExit as exc:  # a sweep job that failed in a launcher's worker (JobFailed)
        return _last_line(exc.line, int(exc.code or 1))
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else _fail(exc.code, 1)
    finally:
        sys.argv = saved
    return 0


def _hydra_argv(argv: list[str], dirs: list[ConfigDir]) -> list[str]:
    """``argv`` for Hydra's own run: the user's ``hydra.searchpath`` (if any) merged with the
    plugins' config folders into one override; Hydra adds ``-cd`` itself."""
    if "--experimental-rerun" in argv:  # a rerun takes its config from the pickle, no overrides
        return argv
    # Hydra's parser reads the overrides as one positional group, so `a=1 --multirun b=1,2`
    # fails ("unrecognized arguments: b=1,2"): the multirun flag goes first, wherever it was
    first = [a for a in argv if a in _MULTIRUN_FLAGS]
    argv = first + [a for a in argv if a not in _MULTIRUN_FLAGS]
    given = [a for a in _positional(argv) if _is_search_path(a)]
    kept = [_absolute_sweep_dir(a) for a in argv if a not in given]
    # next to the other overrides: after a flag (`x=1 --cfg job`) Hydra's parser refuses it
    return _with_overrides(kept, with_search_path(given, dirs))


#: the Hydra callback that writes a sweep folder's provenance.json as a multirun starts
SWEEP_PROVENANCE = ("+hydra.callbacks.oslkit_provenance._target_="
                    "oslkit.provenance.SweepProvenance")


def _sweep_provenance(argv: list[str]) -> list[str]:
    """For a multirun, the override that adds :class:`oslkit.provenance.SweepProvenance` to
    Hydra's callbacks (an override rather than conf/config.yaml, so that an experiment that
    sets its own callbacks keeps it); nothing for a single run, a rerun or a help flag."""
    multirun = any(a in _MULTIRUN_FLAGS or a.upper() == "HYDRA.MODE=MULTIRUN" for a in argv)
    if not multirun or any(a.split("=", 1)[0] in _HANDS_OFF for a in argv):
        return []
    return [SWEEP_PROVENANCE]


def _with_overrides(argv: list[str], extra: list[str]) -> list[str]:
    """``argv`` with ``extra`` overrides next to its own: Hydra's parser takes the overrides
    as one positional group, so one placed after a flag (``… --cfg hydra x=1``) is refused."""
    if not extra:
        return argv
    skip = False
    for i, a in enumerate(argv):
        if skip:
            skip = False
        elif a.startswith("-"):
            skip = a in _FLAGS_WITH_VALUE
        else:
            return argv[:i] + extra + argv[i:]
    return argv + extra


def _absolute_sweep_dir(arg: str) -> str:
    """``hydra.sweep.dir=REL`` made absolute against this process's folder: a launcher's workers
    may run in another folder (a Ray cluster's start in that of `ray start`), and the jobs of
    a sweep must all land in the folder the sweep summary reads."""
    key, sep, value = arg.partition("=")
    if key != "hydra.sweep.dir" or not sep or not value or "${" in value:
        return arg
    path = Path(value.strip("'\"")).expanduser()
    return arg if path.is_absolute() else f"{key}={Path.cwd() / path}"


_MULTIRUN_FLAGS = ("-m", "--multirun")


def _flag_value(argv: list[str], names: set[str]) -> str | None:
    for i, a in enumerate(argv):
        if a in names and i + 1 < len(argv):
            return argv[i + 1]
        if "=" in a and a.split("=", 1)[0] in names:
            return a.split("=", 1)[1]
    return None


def _positional(argv: list[str]) -> list[str]:
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a.startswith("-"):
            skip = a in _FLAGS_WITH_VALUE
            continue
        out.append(a)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m oslkit``: a subcommand (``plugins``, …) or a Hydra run."""
    args = list(sys.argv[1:] if argv is None else argv)
    from .cli import run_command, is_command

    if args and is_command(args[0]):
        return run_command(args[0], args[1:])
    return run_hydra(args)
