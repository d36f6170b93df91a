"""The memories in the cache folder, where experiments build theirs on first use.

An experiment whose retriever has ``path: ${cache_dir}/memory/<name>`` and
``build_if_missing: true`` (``original_3shot``: ``windtunnel_moth``; ``arena_3shot``:
``arena_moth``) builds ``<name>`` there on its first run (:func:`.retriever.build_memory_folder`).
The folder ``<cache_dir>/memory`` then holds, per memory:

* ``<name>/``: the memory, a Qdrant local-mode folder;
* ``<name>.build-log/``: the builder's run folder (``config.yaml``, ``memory_summary.json``,
  ``oslkit.log``, ``.hydra/``);
* ``.<name>.build.lock``: locked while a run builds the memory;
* ``.<name>.building/``: the memory while it is built (renamed to ``<name>`` when complete).

:func:`scan` describes every memory there without ever waiting for, or failing on, one that
another process holds (Qdrant's local mode locks a folder for one client at a time), and
:func:`resolve` turns a memory's name into its folder for the ``memory`` command.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from collections import Counter
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Optional

from .errors import MemoryLockedError, MemoryStoreError, MissingCollectionError
from .store import StoreConfig, open_store

__all__ = ["BUILD_HINT", "BuildFiles", "BuildRecord", "MEMORY_FOLDER", "MemoryEntry", "Origin",
           "build_files", "build_record", "default_cache_dir", "describe", "disk_usage",
           "describe_build", "memory_names", "memory_root", "origin", "provenance", "resolve",
           "scan"]

log = logging.getLogger("oslkit.memory")

#: the subfolder of the cache folder that holds the memories
MEMORY_FOLDER = "memory"
_LOG_SUFFIX = ".build-log"
#: how memories come about (for the messages of an empty or unknown memory)
BUILD_HINT = ("experiments that retrieve experiences build theirs there on first use (e.g. "
              "`python -m oslkit +experiment=original_3shot` builds windtunnel_moth), or build "
              "one with `python -m oslkit +experiment=build_memory task.path={root}/NAME`")


# ---------------------------------------------------------------------------- the layout
@dataclass(frozen=True)
class BuildFiles:
    """The files beside a memory folder that its first-use build writes."""

    #: locked while a run builds the memory
    lock: Path
    #: the memory while it is built
    building: Path
    #: the builder's run folder (config.yaml, memory_summary.json, oslkit.log)
    log_dir: Path


def build_files(path: Path) -> BuildFiles:
    """Where the build of the memory folder ``path`` keeps its lock, work folder and log."""
    return BuildFiles(lock=path.parent / f".{path.name}.build.lock",
                      building=path.parent / f".{path.name}.building",
                      log_dir=path.parent / f"{path.name}{_LOG_SUFFIX}")


def default_cache_dir() -> Path:
    """The cache folder a run uses when ``cache_dir`` is not overridden: the run config's
    default (``$OSLKIT_CACHE_DIR``, else ``~/.cache/oslkit``), resolved as a run resolves it."""
    from omegaconf import OmegaConf

    from oslkit.config import RunConfig

    default = next(f.default for f in dataclasses.fields(RunConfig) if f.name == "cache_dir")
    return Path(str(OmegaConf.create({"cache_dir": default}).cache_dir)).expanduser()


def memory_root(cache_dir: str | Path | None = None) -> Path:
    """``<cache_dir>/memory`` (default cache folder: :func:`default_cache_dir`)."""
    base = Path(cache_dir).expanduser() if cache_dir else default_cache_dir()
    return base / MEMORY_FOLDER


def memory_names(root: Path) -> list[str]:
    """The memory folders' names in ``root``: its folders, less build logs and hidden ones."""
    try:
        entries = list(root.iterdir())
    except OSError:
        return []
    return sorted(p.name for p in entries if p.is_dir() and not p.name.startswith(".")
                  and not p.name.endswith(_LOG_SUFFIX))


def _being_built(root: Path, names: list[str]) -> list[str]:
    """Memories a run is building now: a work folder whose build lock is held."""
    import fcntl

    out = []
    try:
        entries = list(root.iterdir())
    except OSError:
        return []
    for p in entries:
        if not (p.is_dir() and p.name.startswith(".") and p.name.endswith(".building")):
            continue
        name = p.name[1:-len(".building")]
        lock = build_files(root / name).lock
        if name in names or not lock.exists():
            continue
        try:
            fd = os.open(lock, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(fd, fcntl.LOCK_UN)
        except OSError:
            out.append(name)
        finally:
            os.close(fd)
    return sorted(out)


# ---------------------------------------------------------------------------- one memory
@dataclass(frozen=True)
class MemoryEntry:
    """What the listing says about one memory folder (None: not known)."""

    name: str
    path: Path
    experiences: Optional[int] = None
    embedder: Optional[str] = None
    built_from: Optional[str] = None
    size_bytes: Optional[int] = None
    built: Optional[datetime] = None
    #: empty for a readable memory; else why it could not be read ("in use by another process")
    note: str = ""


@dataclass(frozen=True)
class BuildRecord:
    """What a first-use build wrote into its log folder."""

    built_from: Optional[str]
    stored: Optional[int]
    when: Optional[datetime]
    log_dir: Path


def build_record(path: Path) -> BuildRecord | None:
    """The build log beside the memory folder ``path``, or None when there is none."""
    log_dir = build_files(path).log_dir
    summary_path = log_dir / "memory_summary.json"
    if not summary_path.is_file():
        return None
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        when: Optional[datetime] = datetime.fromtimestamp(summary_path.stat().st_mtime)
    except (OSError, ValueError) as exc:
        log.debug("unreadable build summary %s: %s", summary_path, exc)
        return None
    built_from = None
    try:
        from omegaconf import OmegaConf

        cfg = OmegaConf.load(log_dir / "config.yaml")
        # the group options chosen (plume_source: arena, policy: moth_alternate) say more than
        # the component names in the config (filament, moth)
        hydra_yaml = log_dir / ".hydra" / "hydra.yaml"
        choices = OmegaConf.select(OmegaConf.load(hydra_yaml), "hydra.runtime.choices",
                                   default=None) if hydra_yaml.is_file() else None
        chosen = dict(choices) if choices else {}
        episodes = summary.get("episodes", OmegaConf.select(cfg, "episode.trials"))
        plume, policy = (chosen.get(group) or OmegaConf.select(cfg, f"{group}.name")
                         for group in ("plume_source", "policy"))
        built_from = describe_build(cfg.get("experiment", "?"), plume, policy, episodes)
    except Exception as exc:  # a missing or hand-edited config only loses the provenance
        log.debug("unreadable build config in %s: %s", log_dir, exc)
    stored = summary.get("total_in_collection")
    return BuildRecord(built_from=built_from, stored=stored if isinstance(stored, int) else None,
                       when=when, log_dir=log_dir)


def disk_usage(path: Path) -> tuple[int, Optional[datetime]]:
    """Bytes of the files under ``path`` and the newest modification time among them."""
    size, newest = 0, 0.0
    for folder, _, files in os.walk(path):
        for name in files:
            try:
                st = os.stat(os.path.join(folder, name))
            except OSError:
                continue
            size += st.st_size
            if name != ".lock":  # Qdrant writes it on the first open, not when data changes
                newest = max(newest, st.st_mtime)
    return size, datetime.fromtimestamp(newest) if newest else None


def describe_build(experiment: Any, plume_source: Any = None, policy: Any = None,
                   episodes: Any = None) -> str:
    """How a build is described wherever it is shown (``memory list``, ``memory info``, the
    first-use build's log): "experiment: plume source, teacher policy, N episodes", from the
    build log or from the experiences' own metadata alike."""
    parts = [str(p) for p in (plume_source, policy) if p]
    if episodes is not None:
        parts.append(f"{episodes} episodes")
    return f"{experiment}" + (f": {', '.join(parts)}" if parts else "")


def provenance(points: Any) -> Optional[str]:
    """What the experiences were built from, from their own metadata (:func:`describe_build`;
    several builds appended into one memory: most experiences first); for a memory without a
    build log."""
    seen: Counter[str] = Counter()
    for _, exp, _ in points:
        meta = exp.metadata or {}
        if meta.get("experiment"):
            seen[describe_build(meta["experiment"], meta.get("plume_source"),
                                meta.get("policy"), meta.get("episodes"))] += 1
    return "; ".join(k for k, _ in seen.most_common()) or None


def _meta_json(path: Path) -> dict[str, Any]:
    """Qdrant local mode's collection list (``meta.json``), read without opening the folder."""
    try:
        return json.loads((path / "meta.json").read_text(encoding="utf-8")).get("collections") or {}
    except (OSError, ValueError, AttributeError):
        return {}


def _embedder_of(meta: dict[str, Any]) -> Optional[str]:
    ours = ((meta.get("metadata") or {}).get("oslkit") or {})
    if ours.get("embedder"):
        return f"{ours['embedder']} {ours.get('dim', '?')}-d"
    return None


@dataclass(frozen=True)
class Origin:
    """What a memory folder and its build log say without opening the memory."""

    size_bytes: int
    #: when the build log's summary was written, else the newest file in the folder
    built: Optional[datetime]
    #: from the build log (None without one: see :func:`provenance`)
    built_from: Optional[str]
    #: what the build log counted (None without one)
    stored: Optional[int]
    log_dir: Optional[Path]


def origin(path: Path) -> Origin:
    """Size, build date and provenance of the memory folder ``path``."""
    size, changed = disk_usage(path)
    record = build_record(path)
    if record is None:
        return Origin(size, changed, None, None, None)
    return Origin(size, record.when or changed, record.built_from, record.stored, record.log_dir)


def describe(path: Path, collection: str = "experiences") -> MemoryEntry:
    """One memory folder, described for the listing; never raises for a folder that is not a
    memory, nor waits for one another process holds."""
    facts = origin(path)
    entry = MemoryEntry(name=path.name, path=path, size_bytes=facts.size_bytes,
                        built=facts.built, built_from=facts.built_from)
    if not (path / "meta.json").is_file():
        return dataclasses.replace(entry, note="not a memory (no Qdrant meta.json)")
    config = StoreConfig(path=str(path), collection=collection, lock_timeout_s=0)
    try:
        with open_store(config, create_if_missing=False, must_exist=True) as store:
            layout = store.layout
            embedder = f"{layout.embedder or 'unknown'} {layout.dim}-d"
            count = store.count()
            built_from = entry.built_from or provenance(store.points())
        return dataclasses.replace(entry, experiences=count, embedder=embedder,
                                   built_from=built_from)
    except MemoryLockedError:
        # report what the folder says without opening it
        meta = _meta_json(path).get(collection) or {}
        return dataclasses.replace(entry, experiences=facts.stored, embedder=_embedder_of(meta),
                                   note="in use by another process")
    except MissingCollectionError:
        there = ", ".join(sorted(_meta_json(path))) or "none"
        return dataclasses.replace(entry, note=f"no collection {collection!r} (there: {there})")
    except Exception as exc:  # a damaged folder must not stop the listing of the others
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return dataclasses.replace(entry, note=f"unreadable: {text[:120]}")


def scan(root: Path, collection: str = "experiences") -> list[MemoryEntry]:
    """Every memory in ``root``, by name; those being built now are listed as such."""
    names = memory_names(root)
    entries = [describe(root / name, collection) for name in names]
    entries += [MemoryEntry(name=name, path=root / name, note="being built by a run now")
                for name in _being_built(root, names)]
    return sorted(entries, key=lambda e: e.name)


# ---------------------------------------------------------------------------- names
def _is_name(text: str) -> bool:
    return bool(text) and "/" not in text and os.sep not in text and not text.startswith(("~", "."))


def resolve(where: str, root: Path) -> str:
    """A memory folder, URL or name, as the store opens it.

    A URL or an existing path is kept as it is (a path wins over a memory of the same name); a
    bare name is the memory of that name in ``root``; anything else is a path, which the store
    reports as missing.

    Raises:
        MemoryStoreError: a bare name that is neither a folder here nor a memory in ``root``
            (the message lists the memories that are there).
    """
    if where.startswith(("http://", "https://")) or Path(where).expanduser().exists():
        return where
    if not _is_name(where):
        return where
    names = memory_names(root)
    if where in names:
        return str(root / where)
    there = (f"the memories there: {', '.join(names)}" if names else
             "there are none yet: " + BUILD_HINT.format(root=root))
    raise MemoryStoreError(f"there is no memory named {where!r} in {root} (nor a folder "
                           f"{where!r} here); {there}. Pass a memory's name from `python -m "
                           f"oslkit memory list`, or a memory folder's path")
