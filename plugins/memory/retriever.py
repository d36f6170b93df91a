"""``qdrant``: the memory of experiences as a retriever — top-k by cosine similarity.

Each robot's scenario text (from ``encoder=scenario``) is embedded and the k most similar
stored experiences come back best first, for the whole batch of robots in one batched Qdrant
request. Select it with ``retriever=qdrant retriever.path=DIR`` (a memory folder that
``task=build_memory`` wrote), or ``retriever.url=http://…`` for a Qdrant server.
"""

from __future__ import annotations

import json
import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional, Sequence

from omegaconf import OmegaConf

from oslkit.errors import ConfigError
from oslkit.interfaces import BuildContext, Retriever
from oslkit.types import Encoded, Experience, Retrieved

from .catalog import build_files
from .embedders import make_embedder
from .jsonl import import_records, read_jsonl
from .store import MEMORY_DEPENDENCIES, MemoryStore, StoreConfig, StoreMode, open_store

__all__ = ["QdrantConfig", "QdrantRetriever", "build_command", "build_memory_folder",
           "describe_build", "describe_build_config"]

log = logging.getLogger("oslkit.memory")


@dataclass
class QdrantConfig(StoreConfig):
    #: experiences per robot (the paper's 0, 3 and 5 shots)
    k: int = 3
    #: leave out experiences whose cosine similarity is below this (null: keep the top k)
    min_score: Optional[float] = None
    #: create an empty collection when there is none (false: a missing memory is an error)
    create_if_missing: bool = True
    #: refuse add(); a local folder is copied into memory at start and its lock let go, so
    #: several runs can read one memory folder at the same time
    read_only: bool = False
    #: an export file (``memory export``) loaded into an in-memory collection at start: a
    #: run-private memory with no folder to lock (only with path and url unset)
    import_jsonl: Optional[str] = None
    #: when ``path`` holds no memory yet, build one there first, by running
    #: ``python -m oslkit +experiment=build_memory task.path=<path> <build_overrides…>`` in a
    #: child process (by default the moth teacher on the original wind-tunnel map;
    #: build_overrides change that: arena_3shot's build in the arena); the next runs reuse it
    build_if_missing: bool = False
    build_overrides: List[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.build_if_missing and self.mode != StoreMode.local:
            raise ValueError("build_if_missing needs path: a local memory folder to build into")
        if self.k < 0:
            raise ValueError(f"k must be ≥ 0 (0, 3 and 5 are the paper's); got {self.k}")
        if self.min_score is not None and not -1.0 <= self.min_score <= 1.0:
            raise ValueError(f"min_score is a cosine similarity, in [-1, 1]; got {self.min_score}")
        if self.import_jsonl and self.mode != StoreMode.memory:
            raise ValueError("import_jsonl loads a file into an in-memory collection; with path "
                             "or url set, import once with `python -m oslkit memory import "
                             "FILE.jsonl DIR` instead")


def build_command(config: QdrantConfig, into: Path, log_dir: Path, cache_dir: Path) -> list[str]:
    """The command line that builds ``config``'s memory into the folder ``into``."""
    import sys

    return [sys.executable, "-m", "oslkit", "+experiment=build_memory", f"task.path={into}",
            f"task.collection={config.collection}", f"task.embedder={config.embedder}",
            f"cache_dir={cache_dir}", f"hydra.run.dir={log_dir}", "output.progress=false",
            *config.build_overrides]


def describe_build(argv: Sequence[str]) -> str:
    """What the build command ``argv`` builds from, read from the config it composes (Hydra's
    ``--cfg all``, in a child process like the build itself: a Hydra run cannot compose a
    second config in-process): "the moth_alternate teacher on plume source arena (setup arena,
    original map), 20 episodes". Where that config cannot be composed, the overrides it was
    given (the build then fails and says why)."""
    import subprocess

    done = subprocess.run([*argv, "--cfg", "all", "--resolve"], capture_output=True, text=True)
    try:
        if done.returncode != 0:
            raise ValueError(f"exit {done.returncode}")
        return describe_build_config(OmegaConf.create(done.stdout))
    except Exception as exc:  # the description must never be what stops a build
        log.debug("could not compose the memory build's config (%s): %s", exc,
                  (done.stderr or "").strip()[-300:])
        return "`" + " ".join(a for a in argv[3:] if not a.startswith(
            ("task.path=", "hydra.run.dir=", "cache_dir=", "output.progress="))) + "`"


def describe_build_config(cfg: Any) -> str:
    """"the <policy> teacher on plume source <plume> (setup <setup>, original map), N episodes"
    from a composed build config with its ``hydra`` node (group options by the names they were
    chosen by: ``moth_alternate``, not the component's ``moth``)."""
    choices = OmegaConf.select(cfg, "hydra.runtime.choices", default=None) or {}
    teacher = choices.get("policy") or OmegaConf.select(cfg, "policy.name")
    plume = choices.get("plume_source") or OmegaConf.select(cfg, "plume_source.name")
    where = [f"setup {choices['setup']}"] if choices.get("setup") else []
    flip = OmegaConf.select(cfg, "plume_source.flip", default=None)
    if flip is not None:
        where.append("flipped map" if flip else "original map")
    trials = OmegaConf.select(cfg, "episode.trials", default=None)
    return (f"the {teacher} teacher on plume source {plume}"
            + (f" ({', '.join(where)})" if where else "")
            + (f", {trials} episodes" if trials is not None else ""))


def build_memory_folder(path: Path, config: QdrantConfig, cache_dir: Path) -> None:
    """Build the memory at ``path`` unless it exists, with the user-facing builder command in a
    child process (a Hydra run cannot compose a second config in-process). A lock file makes
    concurrent runs wait for one build instead of racing."""
    import fcntl
    import subprocess
    import time

    if path.exists() and any(path.iterdir()):
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    files = build_files(path)
    with open(files.lock, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists() and any(path.iterdir()):
            return  # another run built it while we waited
        tmp, log_dir = files.building, files.log_dir
        shutil.rmtree(tmp, ignore_errors=True)
        argv = build_command(config, tmp, log_dir, cache_dir)
        # say what is built from the build's own config, not from what the default build is
        # (an arena memory is built in the arena, by its moth_alternate teacher)
        log.info("no memory in %s yet: building it from %s; log in %s", path,
                 describe_build(argv), log_dir)
        t0 = time.monotonic()
        done = subprocess.run(argv, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-5:]
            raise ConfigError(f"building the memory {path} failed (exit {done.returncode}): "
                              + " | ".join(tail) + f" — command: {' '.join(argv[1:])}")
        tmp.rename(path)  # complete or absent: an interrupted build is never mistaken for a memory
        log.info("built the memory %s in %.0f s", path, time.monotonic() - t0)


class QdrantRetriever(Retriever):
    """Top-k experiences per robot from a Qdrant collection (local folder, memory or server)."""

    Config = QdrantConfig
    dependencies = MEMORY_DEPENDENCIES

    def __init__(self, config: QdrantConfig, context: BuildContext) -> None:
        super().__init__(config, context)
        self.embedder = make_embedder(config.embedder, config.embedder_options)
        self.embedder.check_available()  # before opening anything: fail fast and cheaply
        if config.build_if_missing:
            build_memory_folder(Path(config.path).expanduser(), config, context.cache_dir)
        # an in-memory collection filled from a file must first be created and written
        seeding = bool(config.import_jsonl)
        self.store: MemoryStore = open_store(
            config, embedder=self.embedder, create_if_missing=config.create_if_missing or seeding,
            read_only=config.read_only and not seeding)
        try:
            if seeding:
                header, records = read_jsonl(Path(config.import_jsonl).expanduser())
                import_records(self.store, header, records)
                self.store.read_only = config.read_only
            log.info("memory %r in %s: %d experiences, %s, k=%d%s", config.collection,
                     self.store.where, self.store.count(), self.embedder.describe(), config.k,
                     f", min_score={config.min_score:g}" if config.min_score is not None else "")
        except BaseException:
            self.store.close()
            raise

    def retrieve(self, encoded: Encoded, k: int | None = None) -> Retrieved:
        k = self.config.k if k is None else int(k)
        texts = encoded.texts
        n = len(texts) if texts is not None else (
            len(encoded.features) if encoded.features is not None else 0)
        if k <= 0 or n == 0:
            return Retrieved.empty(n)
        if texts is None:
            raise ConfigError("retriever=qdrant searches by scenario text, but the encoder "
                              "produced none; use encoder=scenario")
        hits = self.store.search_texts(list(texts), k, self.config.min_score)
        return Retrieved(experiences=[[h.experience for h in row] for row in hits],
                         scores=[[h.score for h in row] for row in hits])

    def add(self, experiences: Sequence[Experience]) -> None:
        self.store.add(experiences)

    def close(self) -> None:
        self.store.close()

    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """An in-memory collection seeded with a few experiences, embedded with ``hashing``
        (the contract check tests the plumbing, not the semantics, so it needs no model)."""
        lines = [
            {"scenario": f"Frame {i}: the odor concentration at the robot is {c:.2f}.",
             "reasoning": f"The concentration {c:.2f} is {'above' if c > 1 else 'below'} the "
                          f"threshold 1.00. Response to user:#### {0 if c > 1 else 1}",
             "action": 0 if c > 1 else 1, "metadata": {"example": True}}
            for i, c in enumerate((0.2, 1.5, 3.0, 6.8, 0.05))]
        path = Path(workdir) / "experiences.jsonl"
        path.write_text("".join(json.dumps(x) + "\n" for x in lines), encoding="utf-8")
        return {"embedder": "hashing", "import_jsonl": str(path)}
