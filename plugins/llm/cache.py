"""An on-disk cache of LLM replies, so a rerun of an experiment replays without model calls.

One JSON file per reply under ``<folder>/<2 hex>/<sha256>.json``; the key is the SHA-256 of the
canonical JSON of (model, messages, parameters). Parameters that could hold a secret (an API key,
an authorization header) are left out of the key, and nothing secret is ever written to a file.
Files are written atomically (a temporary file in the same folder, then :func:`os.replace`), so
concurrent runs sharing one cache never read half a file. Only successful replies are stored:
an error is never cached, so the next run asks again.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from oslkit.types import Completion

__all__ = ["ResponseCache", "cache_key", "public_params"]

log = logging.getLogger(__name__)

#: bump when the key or the file layout changes, so old entries are simply not found
FORMAT = 1
#: parameter names that may carry credentials; they never reach a key or a file
_SECRET = re.compile(r"(api_?key|secret|password|passwd|authorization|bearer|credential|"
                     r"access_token|session_token|headers)", re.IGNORECASE)


def public_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` without the entries whose name suggests a secret."""
    return {k: v for k, v in params.items() if not _SECRET.search(str(k))}


def cache_key(model: str, messages: Sequence[Mapping[str, str]], params: Mapping[str, Any]) -> str:
    """The SHA-256 hex digest of the canonical JSON of (model, messages, public params)."""
    blob = json.dumps({"format": FORMAT, "model": model,
                       "messages": [dict(m) for m in messages],
                       "params": public_params(params)},
                      sort_keys=True, ensure_ascii=False, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class ResponseCache:
    """Replies by key in ``folder`` (created on first write)."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder).expanduser()
        self.hits = 0
        self.misses = 0

    def _path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key}.json"

    def get(self, key: str) -> Completion | None:
        """The cached reply as ``Completion(cached=True, latency_s=0)``, or None."""
        path = self._path(key)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            completion = Completion(text=str(data["text"]), latency_s=0.0,
                                    prompt_tokens=int(data.get("prompt_tokens", 0)),
                                    completion_tokens=int(data.get("completion_tokens", 0)),
                                    cached=True)
        except FileNotFoundError:
            self.misses += 1
            return None
        except (OSError, ValueError, KeyError, TypeError) as exc:  # a damaged entry is a miss
            log.warning("ignoring the unreadable cache entry %s: %s", path, exc)
            self.misses += 1
            return None
        self.hits += 1
        return completion

    def put(self, key: str, model: str, completion: Completion) -> None:
        """Store a successful reply; errors are ignored (never cached) and a failed write only
        logs, because the cache must never stop a run."""
        if completion.error is not None:
            return
        path = self._path(key)
        record = {"format": FORMAT, "model": model, "text": completion.text,
                  "prompt_tokens": completion.prompt_tokens,
                  "completion_tokens": completion.completion_tokens,
                  "latency_s": completion.latency_s, "created": time.time()}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    json.dump(record, fh, ensure_ascii=False)
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError as exc:
            log.warning("could not write the LLM cache entry %s: %s", path, exc)

    def __len__(self) -> int:
        return sum(1 for _ in self.folder.glob("*/*.json")) if self.folder.exists() else 0
