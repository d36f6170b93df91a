"""``python -m oslkit memory …``: find, inspect, search, export and import memories.

* ``memory list`` (or ``memory info``) with no memory: the memories in the cache folder
  (``<cache_dir>/memory``, where experiments build theirs on first use), one row each: name,
  experiences, embedder, what built it, size on disk, date built;
* ``memory info MEMORY``: collection, number of experiences, vector dimension, embedder (and, for
  a folder, what built it, when, and its size);
* ``memory list MEMORY [--limit N] [--full]``: the experiences (``--full``: with reasoning);
* ``memory search MEMORY "concentration 6.8 at (67, 11)" [-k 3] [--min-score S]``: the nearest
  experiences by cosine similarity, embedded with the collection's own embedder;
* ``memory export MEMORY OUT.jsonl [--no-vectors]``: every experience as JSON Lines;
* ``memory import IN.jsonl PATH [--embedder NAME] [--if-exists append]``: load an export (or a
  hand-written file) into a collection; ``export`` then ``import`` is lossless.

``MEMORY`` is the name of a memory in the cache folder (``windtunnel_moth``; see ``memory
list``), a memory folder (Qdrant local mode) or a server URL (``http://host:6333``); an existing
path wins over a name. The cache folder is the runs' ``cache_dir`` (``$OSLKIT_CACHE_DIR``, else
``~/.cache/oslkit``); ``--cache-dir DIR`` looks in another.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from typing import Any, Sequence

from . import catalog
from .embedders import EMBEDDERS, make_embedder
from .errors import MemoryStoreError
from .jsonl import export_jsonl, import_records, read_jsonl
from .store import MemoryStore, StoreConfig, open_store

__all__ = ["main"]

DEFAULT_COLLECTION = "experiences"


def _location(where: str) -> dict[str, Any]:
    return {"url": where} if where.startswith(("http://", "https://")) else {"path": where}


def _config(args: argparse.Namespace, where: str, **extra: Any) -> StoreConfig:
    try:
        return StoreConfig(collection=extra.pop("collection", None) or args.collection
                           or DEFAULT_COLLECTION, api_key_env=args.api_key_env,
                           **_location(where), **extra)
    except ValueError as exc:
        raise MemoryStoreError(str(exc)) from None


def _open(args: argparse.Namespace, where: str) -> MemoryStore:
    """An existing collection (a memory's name, folder or URL), with its own embedder."""
    where = catalog.resolve(where, catalog.memory_root(args.cache_dir))
    return open_store(_config(args, where), create_if_missing=False, read_only=False,
                      must_exist=True)


def _size(n: int | None) -> str:
    if n is None:
        return "–"
    if n < 1000:
        return f"{n} B"
    value, unit = n / 1000, "kB"
    for bigger in ("MB", "GB"):
        if value < 1000:
            break
        value, unit = value / 1000, bigger
    return f"{value:.1f} {unit}"


def _date(when: Any) -> str:
    return when.strftime("%Y-%m-%d %H:%M") if when is not None else "–"


def _table(header: list[str], rows: list[list[str]], right: set[int]) -> str:
    """Columns padded to their widest cell (``right``: right-aligned); trailing blanks cut."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(cell.rjust(w) if i in right else cell.ljust(w)
                       for i, (cell, w) in enumerate(zip(row, widths))).rstrip()
             for row in [header, *rows]]
    return "\n".join(lines) + "\n"


def _short(text: str, width: int) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 1] + "…"


def _print_experience(out: Any, exp: Any, indent: str, full: bool) -> None:
    if full:
        wrap = textwrap.TextWrapper(width=100, initial_indent=indent, subsequent_indent=indent)
        out.write(wrap.fill("scenario:  " + exp.scenario) + "\n")
        out.write(wrap.fill("reasoning: " + exp.reasoning) + "\n")
        if exp.metadata:
            out.write(wrap.fill("metadata:  " + json.dumps(exp.metadata, sort_keys=True)) + "\n")


# ---------------------------------------------------------------------------- commands
def cmd_memories(args: argparse.Namespace) -> int:
    """The memories in the cache folder, one row each."""
    root = catalog.memory_root(args.cache_dir)
    out = sys.stdout
    entries = catalog.scan(root, args.collection or DEFAULT_COLLECTION)
    if not entries:
        hint = catalog.BUILD_HINT.format(root=root)
        out.write(f"no memories in {root}\n{hint[0].upper()}{hint[1:]}; --cache-dir DIR (or "
                  f"OSLKIT_CACHE_DIR) looks in another cache folder.\n")
        return 0
    rows = [[e.name, "–" if e.experiences is None else str(e.experiences), e.embedder or "–",
             e.built_from or "–", _size(e.size_bytes), _date(e.built), e.note]
            for e in entries]
    out.write(f"{len(entries)} memor{'y' if len(entries) == 1 else 'ies'} in {root}:\n")
    out.write(_table(["name", "experiences", "embedder", "built from", "size", "built", ""],
                     rows, right={1, 4}))
    out.write("Use one by name: `python -m oslkit memory info NAME`, `memory list NAME`, "
              "`memory search NAME \"…\"`, `memory export NAME OUT.jsonl`.\n")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    if args.memory is None:
        return cmd_memories(args)
    with _open(args, args.memory) as store:
        info = store.info()
        others = [c for c in store.collections() if c != store.collection]
        folder = store.config.folder
        origin = catalog.origin(folder) if folder is not None else None
        built_from = None if origin is None else (origin.built_from
                                                  or catalog.provenance(store.points()))
    opts = info["embedder_options"]
    embedder = (info["embedder"] or "unknown") + (f" {json.dumps(opts, sort_keys=True)}"
                                                  if opts else "")
    vector = info["vector"] if info["vector"] is not None else "(unnamed)"
    out = sys.stdout
    out.write(f"memory:      {info['where']}\n"
              f"collection:  {info['collection']}\n"
              f"experiences: {info['points']}\n"
              f"dimension:   {info['dim']} ({info['distance']})\n"
              f"embedder:    {embedder}\n"
              f"vector:      {vector}\n")
    if others:
        out.write(f"other collections: {', '.join(others)}\n")
    if origin is not None:
        if built_from:
            out.write(f"built from:  {built_from}\n")
        log_dir = f" (build log: {origin.log_dir})" if origin.log_dir else ""
        out.write(f"built:       {_date(origin.built)}{log_dir}\n"
                  f"size:        {_size(origin.size_bytes)} on disk\n")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    if args.memory is None:
        return cmd_memories(args)
    out = sys.stdout
    with _open(args, args.memory) as store:
        total = store.count()
        out.write(f"{total} experiences in collection {store.collection!r} ({store.where})\n")
        for i, (pid, exp, _) in enumerate(store.points()):
            if args.limit and i >= args.limit:
                out.write(f"… {total - i} more (--limit 0 lists all)\n")
                break
            out.write(f"{i + 1:>5}  {pid}  action {exp.action}  {_short(exp.scenario, 90)}\n")
            _print_experience(out, exp, "       ", args.full)
    return 0


def cmd_search(args: argparse.Namespace) -> int:
    out = sys.stdout
    with _open(args, args.memory) as store:
        hits = store.search_texts([args.query], args.k, args.min_score)[0]
        out.write(f"{len(hits)} of {store.count()} experiences in collection "
                  f"{store.collection!r} ({store.where}), by cosine similarity to "
                  f"{args.query!r} ({store.embedder.describe()}):\n")
        for rank, hit in enumerate(hits, start=1):
            out.write(f"{rank:>3}  {hit.score:.4f}  action {hit.experience.action}  "
                      f"{_short(hit.experience.scenario, 90)}\n")
            _print_experience(out, hit.experience, "     ", True)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    with _open(args, args.memory) as store:
        n = export_jsonl(store, args.out, vectors=not args.no_vectors)
        where = store.where
    sys.stdout.write(f"exported {n} experiences from {where} to {args.out}\n")
    return 0


def _option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def cmd_import(args: argparse.Namespace) -> int:
    header, records = read_jsonl(args.file)
    header = header or {}
    name = args.embedder or header.get("embedder") or "minilm"
    if args.embedder_option:
        options = dict(args.embedder_option)
    elif name == header.get("embedder"):
        options = dict(header.get("embedder_options") or {})
    else:
        options = {}
    try:
        embedder = make_embedder(name, options)
    except ValueError as exc:
        raise MemoryStoreError(str(exc)) from None
    embedder.check_available()
    config = _config(args, args.memory, collection=args.collection or header.get("collection"),
                     embedder=name, embedder_options=options)
    with open_store(config, embedder=embedder, create_if_missing=True) as store:
        existing = store.count()
        if existing and args.if_exists == "error":
            raise MemoryStoreError(f"the collection {store.collection!r} in {store.where} already "
                                   f"holds {existing} experiences; pass --if-exists append or "
                                   f"--if-exists overwrite")
        if existing and args.if_exists == "overwrite":
            store.clear()
        n = import_records(store, header, records)
        total, where = store.count(), store.where
    sys.stdout.write(f"imported {n} experiences from {args.file} into collection "
                     f"{config.collection!r} ({where}); it holds {total}\n")
    return 0


# ---------------------------------------------------------------------------- parser
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m oslkit memory", formatter_class=argparse.RawDescriptionHelpFormatter,
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--collection", help=f"the collection (default {DEFAULT_COLLECTION!r}; "
                                             f"import: the file's)")
    common.add_argument("--api-key-env", metavar="VAR",
                        help="environment variable holding a Qdrant server's API key")
    common.add_argument("--cache-dir", metavar="DIR",
                        help="the cache folder whose memory/ holds the memories that experiments "
                             "build (default: the runs' cache_dir: $OSLKIT_CACHE_DIR, else "
                             "~/.cache/oslkit)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    mem = ("a memory's name in the cache folder (see `memory list`), a memory folder or a Qdrant "
           "server URL")
    listing = " (none: list the memories in the cache folder)"

    p = sub.add_parser("info", parents=[common], help="size, dimension and embedder of a memory "
                                                      "(none named: the cache's memories)")
    p.add_argument("memory", metavar="MEMORY", nargs="?", help=mem + listing)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("list", parents=[common], help="list the experiences of a memory (none "
                                                      "named: the cache's memories)")
    p.add_argument("memory", metavar="MEMORY", nargs="?", help=mem + listing)
    p.add_argument("--limit", type=int, default=20, help="at most this many (0: all; default 20)")
    p.add_argument("--full", action="store_true", help="also print reasoning and metadata")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("search", parents=[common], help="nearest experiences to a text")
    p.add_argument("memory", metavar="MEMORY", help=mem)
    p.add_argument("query", help="a scenario text, e.g. 'concentration 6.8 at (67, 11)'")
    p.add_argument("-k", type=int, default=3, help="how many (default 3)")
    p.add_argument("--min-score", type=float, default=None, help="minimum cosine similarity")
    p.set_defaults(func=cmd_search)

    p = sub.add_parser("export", parents=[common], help="write the experiences as JSON Lines")
    p.add_argument("memory", metavar="MEMORY", help=mem)
    p.add_argument("out", metavar="OUT.jsonl")
    p.add_argument("--no-vectors", action="store_true",
                   help="leave the vectors out (an import then embeds the scenarios again)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("import", parents=[common], help="load JSON Lines into a collection")
    p.add_argument("file", metavar="IN.jsonl")
    p.add_argument("memory", metavar="PATH", help="a memory folder or a Qdrant server URL "
                                                  "(created if missing)")
    p.add_argument("--embedder", choices=sorted(EMBEDDERS),
                   help="embedder of a new collection (default: the file's, else minilm); "
                        "another embedder than the file's re-embeds the scenarios")
    p.add_argument("--embedder-option", action="append", type=_option, metavar="KEY=VALUE",
                   help="an embedder option, e.g. dim=128 (repeatable)")
    p.add_argument("--if-exists", choices=("error", "append", "overwrite"), default="error",
                   help="when the collection already holds experiences (default: error)")
    p.set_defaults(func=cmd_import)
    return parser


def main(argv: Sequence[str]) -> int:
    parser = _parser()
    args = parser.parse_args(list(argv))
    if getattr(args, "k", 0) < 0:
        parser.error("-k must be ≥ 0")
    return int(args.func(args))
