"""The call path shared by every litellm-based backend: how a batch of requests is sent.

Every request of a batch goes out concurrently with ``litellm.acompletion`` (bounded by
``concurrency``), so ten robots against a remote API take about as long as one. The jobs of a
sweep share ``sweep_concurrency`` and ``requests_per_minute`` across their processes, and a 429
pauses all of them (:mod:`.limits`). Each request has
a per-attempt ``timeout_s``, up to ``max_retries`` retries with exponential backoff (``backoff_s``,
doubling, at most ``max_backoff_s``; a server's ``Retry-After`` is honoured up to that cap), and
a total deadline, so a call never hangs. A request that still fails comes back as
``Completion(error="<kind>: <reason>")`` (the kinds: :mod:`.failures`). Identical requests are
replayed from the on-disk cache (:mod:`.cache`); errors are never cached. The API key never
reaches a log or an error message: both are scrubbed of it.

litellm is imported lazily (it is slow to import) and only after ``LITELLM_LOCAL_MODEL_COST_MAP``
is set (``oslkit/__init__.py`` does it), so importing it never reaches the network.

Every call of a backend runs on one private event loop in a background thread: litellm caches
its HTTP clients per event loop, and the policy's blocking :meth:`complete` would otherwise make
a new loop per step and strand them.

The backends themselves (which model, which server, which key) are :mod:`.litellm_backend` and
:mod:`.local`.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import hashlib
import logging
import math
import os
import re
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

from oslkit.extras import Dependency, require
from oslkit.interfaces import LLMBackend
from oslkit.types import ChatRequest, Completion

from .cache import ResponseCache, cache_key
from .failures import Failure, classify_error
from .limits import SharedLimiter

__all__ = ["CACHE_FOLDER", "CallConfig", "LiteLLMCaller", "NO_KEY", "import_litellm"]

log = logging.getLogger(__name__)

#: a key for servers that need none (llama-cpp-python, vLLM without --api-key): the OpenAI
#: client refuses to send a request without some key
NO_KEY = "sk-no-key-needed"
CACHE_FOLDER = "llm_responses"
#: where the sweep-wide request limits are shared (see :mod:`.limits`)
LIMITS_FOLDER = "llm_limits"


def import_litellm():
    """Import litellm quietly (no telemetry, no "give feedback" banners, no network)."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    # pydantic warns about litellm's own TypedDicts when litellm builds its error types; that
    # is litellm's business, not the user's
    warnings.filterwarnings("ignore", message=r".*`ReadOnly` qualifier", category=UserWarning)
    litellm = require("litellm", by="the LLM backends (litellm, smollm2)", extra="llm")

    litellm.telemetry = False
    litellm.suppress_debug_info = True
    litellm.set_verbose = False
    litellm.drop_params = True  # a param one provider lacks is dropped, not an error per call
    # litellm's loggers repeat failures that come back to us as exceptions anyway, and httpx
    # logs every request at INFO; quiet both unless the user chose a level for them
    for name, level in (("LiteLLM", logging.CRITICAL), ("LiteLLM Router", logging.CRITICAL),
                        ("LiteLLM Proxy", logging.CRITICAL), ("httpx", logging.WARNING)):
        logger = logging.getLogger(name)
        if logger.level == logging.NOTSET:
            logger.setLevel(level)
    return litellm


# ---------------------------------------------------------------------------- config
@dataclass
class CallConfig:
    """How calls are made: shared by every litellm-based backend."""

    #: seconds one attempt may take
    timeout_s: float = 60.0
    #: retries after a failed attempt (unreachable, timeout, 429, 5xx); 0 = try once
    max_retries: int = 2
    #: the wait before the first retry; doubles each retry
    backoff_s: float = 1.0
    #: the longest wait between attempts (also caps a server's Retry-After)
    max_backoff_s: float = 20.0
    #: at most this many requests in flight at once (in this process)
    concurrency: int = 10
    #: at most this many requests in flight at once across every process that shares
    #: ``limits_dir``: all jobs of a sweep (see :mod:`.limits`); None: no shared limit
    sweep_concurrency: Optional[int] = None
    #: at most this many requests (attempts) start in any 60 s across those processes; None: no
    #: limit. A 429 makes every process of the sweep wait (Retry-After, else the back-off)
    requests_per_minute: Optional[int] = None
    #: the folder through which processes share those limits; None:
    #: <run cache_dir>/llm_limits/<model> (a sweep's jobs share their cache_dir)
    limits_dir: Optional[str] = None
    #: default sampling parameters; a request's own params win
    temperature: float = 0.0
    max_tokens: int = 256
    #: more parameters for every call (top_p, seed, stop, …)
    params: Dict[str, Any] = field(default_factory=dict)
    #: replay identical requests from the on-disk cache (<cache_dir>/llm_responses)
    cache: bool = True
    #: the cache folder; None: <run cache_dir>/llm_responses
    cache_dir: Optional[str] = None

    def __post_init__(self) -> None:
        if not self.timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0; got {self.timeout_s}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be ≥ 0; got {self.max_retries}")
        if self.backoff_s < 0 or self.max_backoff_s < 0:
            raise ValueError("backoff_s and max_backoff_s must be ≥ 0")
        if self.concurrency < 1:
            raise ValueError(f"concurrency must be ≥ 1; got {self.concurrency}")
        if self.max_tokens < 1:
            raise ValueError(f"max_tokens must be ≥ 1; got {self.max_tokens}")
        if self.sweep_concurrency is not None and self.sweep_concurrency < 1:
            raise ValueError(f"sweep_concurrency must be ≥ 1 (or null); got {self.sweep_concurrency}")
        if self.requests_per_minute is not None and self.requests_per_minute < 1:
            raise ValueError(f"requests_per_minute must be ≥ 1 (or null); got "
                             f"{self.requests_per_minute}")

    @property
    def shared_limits(self) -> bool:
        return self.sweep_concurrency is not None or self.requests_per_minute is not None

    @property
    def deadline_s(self) -> float:
        """The longest one request can take, retries and waits included."""
        return self.timeout_s * (self.max_retries + 1) + self.max_backoff_s * self.max_retries + 1.0


# ---------------------------------------------------------------------------- the loop
class _LoopThread:
    """A private asyncio event loop running in a daemon thread."""

    def __init__(self, name: str) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name=name, daemon=True)
        self.thread.start()

    def submit(self, coro) -> concurrent.futures.Future:
        return asyncio.run_coroutine_threadsafe(coro, self.loop)

    def close(self, timeout_s: float = 5.0) -> None:
        async def _shutdown() -> None:
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            try:  # close litellm's cached HTTP sessions of this loop (quiet unclosed warnings)
                import litellm

                closer = getattr(litellm, "close_litellm_async_clients", None)
                if closer is not None:
                    await asyncio.wait_for(closer(), timeout_s)
            except Exception:  # best effort at shutdown
                pass

        if self.loop.is_running():
            try:
                asyncio.run_coroutine_threadsafe(_shutdown(), self.loop).result(timeout_s + 1)
            except Exception:  # shutting down must not raise
                pass
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(timeout_s)
        if not self.loop.is_running():
            self.loop.close()


# ---------------------------------------------------------------------------- the caller
class LiteLLMCaller(LLMBackend):
    """The shared call path: cache, concurrency, retries, deadline, error kinds.

    A backend sets ``model``, ``model_id`` and the key in its ``__init__`` and may override
    :meth:`_params` (what a request is sent with) and :meth:`_slot_bases` (which server a
    request in flight goes to)."""

    Config = CallConfig
    dependencies = (Dependency("litellm", extra="llm"),)

    def __init__(self, config: CallConfig, context) -> None:
        super().__init__(config, context)
        self._litellm = import_litellm()
        self.model: str = ""
        self.model_id: str = ""  # what identifies the model in cache keys
        self._api_base: str | None = None
        self._api_key: str | None = None
        self._key_variable: str | None = None
        self._loop: _LoopThread | None = None
        self._lock = threading.Lock()
        self._slots: asyncio.Queue | None = None  # free call slots, each naming its server
        folder = Path(config.cache_dir).expanduser() if config.cache_dir else Path(context.cache_dir) / CACHE_FOLDER
        self.cache: ResponseCache | None = ResponseCache(folder) if config.cache else None
        self.calls = 0  # HTTP attempts made (for tests and benchmarks)
        self.limiter: SharedLimiter | None = None  # made by _make_limiter, once model is known

    def _make_limiter(self) -> SharedLimiter | None:
        """The sweep-wide limits (``sweep_concurrency``, ``requests_per_minute``), shared
        through ``limits_dir`` (default: per model and server under the run's cache folder)."""
        cfg = self.config
        if not cfg.shared_limits:
            return None
        if cfg.limits_dir:
            folder = Path(cfg.limits_dir).expanduser()
        else:
            ident = f"{self.model}|{self._api_base or ''}"
            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.model)[:40]
            folder = (Path(self.context.cache_dir) / LIMITS_FOLDER
                      / f"{name}-{hashlib.sha256(ident.encode()).hexdigest()[:8]}")
        limiter = SharedLimiter(folder, cfg.sweep_concurrency, cfg.requests_per_minute)
        log.info("LLM requests to %s: at most %s", self.model, limiter.describe())
        return limiter

    def _budget(self) -> Any:
        """The shared budget of one attempt (a no-op without shared limits)."""
        if self.limiter is None and self.config.shared_limits and self.model:
            self.limiter = self._make_limiter()
        return self.limiter.request() if self.limiter is not None else contextlib.nullcontext()

    # what a request is sent with
    def _params(self, request: ChatRequest) -> dict[str, Any]:
        cfg = self.config
        return {"temperature": cfg.temperature, "max_tokens": cfg.max_tokens, **cfg.params,
                **dict(request.params)}

    def _slot_bases(self) -> list[str | None]:
        """One entry per request that may be in flight at once: the server it goes to."""
        return [self._api_base] * self.config.concurrency

    def _scrub(self, text: str) -> str:
        key = self._api_key
        if key and key != NO_KEY and len(key) >= 4:
            text = text.replace(key, "***")
        return text

    # the loop
    def _ensure_loop(self) -> _LoopThread:
        with self._lock:
            if self._loop is None:
                self._loop = _LoopThread(f"oslkit-llm-{self.name or type(self).__name__}")
            return self._loop

    def complete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        """Blocking: answers ``requests`` concurrently on the backend's own event loop."""
        requests = list(requests)
        if not requests:
            return []
        future = self._ensure_loop().submit(self._batch(requests))
        waves = math.ceil(len(requests) / len(self._slot_bases()))
        # waiting for a shared budget has no bound here: each attempt still has its timeout
        limit = None if self.config.shared_limits else self.config.deadline_s * waves + 5.0
        try:
            return future.result(timeout=limit)
        except concurrent.futures.TimeoutError:  # the per-request deadlines make this a safety net
            future.cancel()
            return [Completion("", error=f"timeout: no reply within {self.config.deadline_s * waves:g} s")
                    for _ in requests]
        except BaseException:  # Ctrl-C while waiting: stop the calls in flight too
            future.cancel()
            raise

    async def acomplete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        requests = list(requests)
        if not requests:
            return []
        return await asyncio.wrap_future(self._ensure_loop().submit(self._batch(requests)))

    async def _batch(self, requests: list[ChatRequest]) -> list[Completion]:
        if self._slots is None:  # created on (and bound to) the backend's loop
            self._slots = asyncio.Queue()
            for base in self._slot_bases():
                self._slots.put_nowait(base)
        return list(await asyncio.gather(*(self._one(r) for r in requests)))

    async def _one(self, request: ChatRequest) -> Completion:
        params = self._params(request)
        messages = [dict(m) for m in request.messages]
        key = cache_key(self.model_id, messages, params) if self.cache is not None else None
        if key is not None:
            hit = self.cache.get(key)
            if hit is not None:
                return hit
        assert self._slots is not None
        base = await self._slots.get()  # waits while `concurrency` requests are in flight
        t0 = time.monotonic()
        # with a shared budget, waiting for it is not part of the deadline (attempts keep theirs)
        deadline = None if self.config.shared_limits else self.config.deadline_s
        try:
            completion = await asyncio.wait_for(self._attempts(messages, params, base, t0), deadline)
        except asyncio.TimeoutError:
            completion = Completion("", latency_s=time.monotonic() - t0,
                                    error=f"timeout: no reply within the deadline of {deadline:g} s")
        finally:
            self._slots.put_nowait(base)
        if key is not None and completion.error is None:
            self.cache.put(key, self.model_id, completion)
        return completion

    async def _attempts(self, messages: list[dict], params: dict, api_base: str | None,
                        t0: float) -> Completion:
        cfg = self.config
        failure = Failure("error", "no attempt made", False)
        attempts = 0
        for attempt in range(cfg.max_retries + 1):
            attempts += 1
            self.calls += 1
            async with self._budget():
                try:
                    response = await asyncio.wait_for(self._litellm.acompletion(
                        model=self.model, messages=messages, api_base=api_base,
                        api_key=self._api_key, timeout=cfg.timeout_s, max_retries=0,
                        **params), cfg.timeout_s + 1.0)
                except asyncio.CancelledError:
                    raise
                except Exception as exc:  # every failure becomes a Completion.error, never a raise
                    response = None
                    failure = classify_error(exc, self._key_variable)  # asyncio's timeout too
                    if failure.kind == "timeout":  # litellm's own wording is long and says less
                        failure = Failure("timeout", f"no reply within {cfg.timeout_s:g} s", True)
                    wait = self._backoff(attempt, failure)
                    if failure.kind == "rate_limited" and self.limiter is not None:
                        # every job of the sweep holds off, not only this one; recorded while
                        # this request still holds its slot, so a job waiting for it sees the pause
                        self.limiter.pause(wait)
            if response is not None:
                return self._completion(response, time.monotonic() - t0)
            if not failure.retry or attempt == cfg.max_retries:
                break
            log.info("LLM call failed (%s: %s); retry %d of %d in %.2g s", failure.kind,
                     self._scrub(failure.reason), attempt + 1, cfg.max_retries, wait)
            await asyncio.sleep(wait)
        tries = f" (after {attempts} attempts)" if attempts > 1 else ""
        return Completion("", latency_s=time.monotonic() - t0,
                          error=self._scrub(f"{failure.kind}: {failure.reason}{tries}"))

    def _backoff(self, attempt: int, failure: Failure) -> float:
        """Seconds to wait before retry ``attempt + 1``: exponential, at least a Retry-After."""
        cfg = self.config
        wait = min(cfg.backoff_s * 2 ** attempt, cfg.max_backoff_s)
        if failure.retry_after_s is not None:
            wait = min(max(wait, failure.retry_after_s), cfg.max_backoff_s)
        return wait

    def _completion(self, response: Any, latency_s: float) -> Completion:
        try:
            text = response.choices[0].message.content
        except (AttributeError, IndexError, KeyError, TypeError):
            return Completion("", latency_s=latency_s, error="bad_reply: the reply has no message")
        usage = getattr(response, "usage", None)
        return Completion(text=text if isinstance(text, str) else "", latency_s=latency_s,
                          prompt_tokens=int(getattr(usage, "prompt_tokens", 0) or 0),
                          completion_tokens=int(getattr(usage, "completion_tokens", 0) or 0))

    def close(self) -> None:
        if self._loop is not None:
            self._loop.close()
            self._loop = None
            self._slots = None
