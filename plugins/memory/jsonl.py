"""Export a memory to JSON Lines and import it back, losslessly.

The file's first line is a header naming the layout; every further line is one experience::

    {"oslkit_memory": 1, "collection": "experiences", "embedder": "minilm",
     "embedder_options": {}, "dim": 384, "distance": "Cosine", "count": 2}
    {"id": "5f0c…", "scenario": "Frame 3: …", "reasoning": "… Response to user:#### 0",
     "action": 0, "metadata": {"trial": 0, "step": 3}, "vector": [0.01, …]}

On import, ids and payloads are kept as they are; the vectors are reused when the header's
embedder (name, options, dimension) is the target collection's, and otherwise the scenarios are
embedded again (so an export is also how a memory moves to another embedder). The header and
``id``, ``metadata`` and ``vector`` are optional, so a hand-written file of
``{"scenario", "reasoning", "action"}`` lines imports too.
"""

from __future__ import annotations

import json
import logging
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from oslkit.types import Experience

from .errors import MemoryStoreError
from .store import FORMAT, MemoryStore, experience_id, experience_payload

__all__ = ["HEADER_KEY", "Record", "export_jsonl", "import_records", "read_jsonl"]

log = logging.getLogger("oslkit.memory")

HEADER_KEY = "oslkit_memory"


@dataclass(frozen=True)
class Record:
    """One experience line of an export file."""

    id: str | int | None
    experience: Experience
    vector: list[float] | None = None


def header_for(store: MemoryStore) -> dict[str, Any]:
    layout = store.layout
    return {HEADER_KEY: FORMAT, "collection": store.collection, "embedder": layout.embedder,
            "embedder_options": dict(layout.embedder_options), "dim": layout.dim,
            "distance": layout.distance, "count": store.count()}


def export_jsonl(store: MemoryStore, out: str | Path, *, vectors: bool = True) -> int:
    """Write every experience of ``store`` to ``out`` (atomically); returns how many."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    n = 0
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(json.dumps(header_for(store), ensure_ascii=False) + "\n")
        for pid, exp, vec in store.points(with_vectors=vectors):
            rec: dict[str, Any] = {"id": pid, **experience_payload(exp)}
            if vec is not None:
                rec["vector"] = vec.tolist()
            fh.write(json.dumps(rec, ensure_ascii=False) + "\n")
            n += 1
    os.replace(tmp, out)
    return n


def _check_id(value: Any, where: str) -> str | int | None:
    if value is None:
        return None
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return value
    if isinstance(value, str):
        try:
            return str(uuid.UUID(value))
        except ValueError:
            pass
    raise MemoryStoreError(f"{where}: id must be an unsigned integer or a UUID string (what "
                           f"Qdrant accepts); got {value!r}")


def _record(data: Any, where: str) -> Record:
    if not isinstance(data, dict):
        raise MemoryStoreError(f"{where}: expected a JSON object, got {type(data).__name__}")
    scenario, action = data.get("scenario"), data.get("action")
    if not isinstance(scenario, str) or not scenario:
        raise MemoryStoreError(f"{where}: 'scenario' must be a non-empty string")
    if not isinstance(action, int) or isinstance(action, bool) or action < 0:
        raise MemoryStoreError(f"{where}: 'action' must be an action id (an integer ≥ 0); "
                               f"got {action!r}")
    reasoning = data.get("reasoning", "")
    metadata = data.get("metadata") or {}
    if not isinstance(reasoning, str) or not isinstance(metadata, dict):
        raise MemoryStoreError(f"{where}: 'reasoning' must be a string and 'metadata' an object")
    vector = data.get("vector")
    if vector is not None and (not isinstance(vector, list)
                               or not all(isinstance(v, (int, float)) for v in vector)):
        raise MemoryStoreError(f"{where}: 'vector' must be a list of numbers")
    return Record(_check_id(data.get("id"), where),
                  Experience(scenario, reasoning, action, metadata), vector)


def read_jsonl(path: str | Path) -> tuple[dict[str, Any] | None, list[Record]]:
    """(header or None, records) of an export file; errors name the file and line."""
    path = Path(path)
    if not path.is_file():
        raise MemoryStoreError(f"there is no file {path} to import")
    header: dict[str, Any] | None = None
    records: list[Record] = []
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            where = f"{path}:{lineno}"
            try:
                data = json.loads(line)
            except json.JSONDecodeError as exc:
                raise MemoryStoreError(f"{where}: not valid JSON ({exc.msg})") from None
            if isinstance(data, dict) and HEADER_KEY in data:
                if lineno != 1 and records:
                    raise MemoryStoreError(f"{where}: the header must be the first line")
                if data[HEADER_KEY] != FORMAT:
                    raise MemoryStoreError(f"{where}: export format {data[HEADER_KEY]!r}; this "
                                           f"oslkit reads format {FORMAT}")
                header = data
                continue
            records.append(_record(data, where))
    return header, records


def _same_embedder(header: Mapping[str, Any] | None, store: MemoryStore) -> bool:
    if not header:
        return False
    layout = store.layout
    return (header.get("embedder") == layout.embedder and header.get("dim") == layout.dim
            and dict(header.get("embedder_options") or {}) == dict(layout.embedder_options))


def import_records(store: MemoryStore, header: Mapping[str, Any] | None,
                   records: list[Record]) -> int:
    """Add ``records`` to ``store``; returns how many. Vectors are reused only when they were
    made by the store's embedder (see the module docs)."""
    if not records:
        return 0
    with_vectors = all(r.vector is not None for r in records)
    reuse = with_vectors and _same_embedder(header, store)
    if with_vectors and not reuse:
        log.info("re-embedding %d scenarios with %s (the file's vectors were made by %s)",
                 len(records), store.embedder.describe(),
                 (header or {}).get("embedder") or "an unnamed embedder")
    vectors = np.asarray([r.vector for r in records], dtype=np.float32) if reuse else None
    ids = [r.id if r.id is not None else experience_id(r.experience) for r in records]
    store.add([r.experience for r in records], vectors=vectors, ids=ids)
    return len(records)
