"""Errors of the memory plugin. Each is an :class:`oslkit.errors.OslkitError`: the command line
prints its message (no traceback) and exits with status 2."""

from __future__ import annotations

from oslkit.errors import ConfigError, OslkitError

__all__ = [
    "EmbedderUnavailableError", "EmbeddingMismatchError", "MemoryLockedError",
    "MemoryServerError", "MemoryStoreError", "MissingCollectionError", "ReadOnlyMemoryError",
]


class MemoryStoreError(OslkitError):
    """A memory (a Qdrant collection) cannot be opened, read or written."""


class MemoryLockedError(MemoryStoreError):
    """A local memory folder is held by another Qdrant client (another process, usually)."""


class MemoryServerError(MemoryStoreError):
    """The configured Qdrant server cannot be reached, or refused the request."""


class MissingCollectionError(MemoryStoreError):
    """The collection does not exist and may not be created."""


class EmbeddingMismatchError(MemoryStoreError):
    """The collection's vectors were made by another embedder, or have another dimension."""


class ReadOnlyMemoryError(MemoryStoreError):
    """Something tried to add experiences to a memory opened read-only."""


class EmbedderUnavailableError(ConfigError):
    """The package an embedder needs is not installed (the message names it and the pip command)."""
