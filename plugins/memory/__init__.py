"""Memory of experiences: embedders, the ``qdrant`` retriever, the ``build_memory`` task and the
``python -m oslkit memory`` command. See ``docs/memory.md``.

An experience is a human-question / LLM-response pair: the scenario text, the reasoning and the
action (:class:`oslkit.types.Experience`). Experiences are embedded with a sentence embedder
(all-MiniLM-L6-v2 by default, offline) and stored in a Qdrant collection — in memory, in a
local folder, or on a Qdrant server — and retrieved top-k by cosine similarity.
"""

from __future__ import annotations

from oslkit import hookimpl

from .builder import BuildMemoryConfig, BuildMemoryTask
from .embedders import EMBEDDERS, Embedder, HashingEmbedder, MiniLMEmbedder, make_embedder
from .errors import (EmbedderUnavailableError, EmbeddingMismatchError, MemoryLockedError,
                     MemoryServerError, MemoryStoreError, MissingCollectionError,
                     ReadOnlyMemoryError)
from .jsonl import export_jsonl, import_records, read_jsonl
from .retriever import QdrantConfig, QdrantRetriever
from .store import Hit, MemoryStore, StoreConfig, open_store

__all__ = [
    "BuildMemoryConfig", "BuildMemoryTask", "EMBEDDERS", "Embedder", "EmbedderUnavailableError",
    "EmbeddingMismatchError", "Hit", "HashingEmbedder", "MemoryLockedError", "MemoryServerError",
    "MemoryStore", "MemoryStoreError", "MiniLMEmbedder", "MissingCollectionError",
    "QdrantConfig", "QdrantRetriever", "ReadOnlyMemoryError", "StoreConfig", "export_jsonl",
    "import_records", "make_embedder", "open_store", "read_jsonl",
]


@hookimpl
def register_retrievers(register):
    register("qdrant", QdrantRetriever)


@hookimpl
def register_tasks(register):
    register("build_memory", BuildMemoryTask)


def _memory_command(argv: list[str]) -> int:
    from .cli import main

    return main(argv)


@hookimpl
def register_commands(register):
    register("memory", _memory_command,
             "inspect, search, export and import memories of experiences (Qdrant collections)")
