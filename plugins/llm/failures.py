"""What went wrong with an LLM call: the fault kinds, and how an exception is sorted into one.

A request that still fails after its retries (see :mod:`.calls`) comes back as
``Completion(error="<kind>: <reason>")`` and the policy falls back; the kinds are:

========================  =====================================================  ==========
kind                      what happened                                          retried
========================  =====================================================  ==========
``unreachable``           no connection (refused, DNS, reset)                    yes
``timeout``               no reply within ``timeout_s`` (or the total deadline)  yes
``rate_limited``          HTTP 429                                               yes
``server_error``          HTTP 5xx                                               yes
``auth``                  HTTP 401/403: the key was rejected                     no
``bad_request``           another HTTP 4xx (unknown model, context too long …)   no
``bad_reply``             a reply that is not an OpenAI chat completion          no
========================  =====================================================  ==========

:func:`classify_error` reads only the exception (and litellm's exception types, so it runs after a
backend has imported litellm through :func:`.calls.import_litellm`).
"""

from __future__ import annotations

import asyncio
import re
from dataclasses import dataclass

__all__ = ["Failure", "classify_error"]


# one failed attempt: its kind (above), a short reason, and whether another attempt may help
@dataclass(frozen=True)
class Failure:
    kind: str
    reason: str
    retry: bool
    retry_after_s: float | None = None


_PREFIX = re.compile(r"^\s*(?:litellm\.)?\w+(?:Error|Exception)\s*(?::|-)\s*")
_CONNECT = {"ConnectError", "ClientConnectorError", "ClientConnectionError", "ClientOSError",
            "ServerDisconnectedError", "RemoteProtocolError", "APIConnectionError"}
_TIMEOUT = {"APITimeoutError", "TimeoutException", "ReadTimeout", "ConnectTimeout",
            "ServerTimeoutError", "Timeout"}


def _short(exc: BaseException, limit: int = 160) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    for _ in range(4):  # "litellm.RateLimitError: RateLimitError: OpenAIException - …"
        text = _PREFIX.sub("", text, count=1)
    return text[:limit] or type(exc).__name__


def _chain(exc: BaseException) -> list[BaseException]:
    """``exc`` and what caused it (litellm wraps the HTTP library's exception several times)."""
    seen: list[BaseException] = []
    while exc is not None and exc not in seen and len(seen) < 12:
        seen.append(exc)
        exc = exc.__cause__ or exc.__context__
    return seen


def _status(exc: BaseException) -> int | None:
    for attr in ("status_code", "code"):
        value = getattr(exc, attr, None)
        if isinstance(value, int):
            return value
        if isinstance(value, str) and value.isdigit():
            return int(value)
    response = getattr(exc, "response", None)
    value = getattr(response, "status_code", None)
    return value if isinstance(value, int) else None


def _retry_after(exc: BaseException) -> float | None:
    for source in (getattr(getattr(exc, "response", None), "headers", None),
                   getattr(exc, "litellm_response_headers", None)):
        try:
            value = source.get("retry-after") if source is not None else None
        except Exception:  # headers of an odd type: no hint
            value = None
        if value is not None:
            try:
                return max(0.0, float(value))
            except ValueError:
                return None  # an HTTP date: not worth parsing, use our own backoff
    return None


def classify_error(exc: BaseException, key_variable: str | None = None) -> Failure:
    """What kind of failure ``exc`` (raised by ``litellm.acompletion``) is, and whether to retry.

    litellm reports a refused connection and an unparsable reply as HTTP 500, so the chain of
    causes is read first: the HTTP library's own exception says what really happened.
    """
    import json

    import litellm

    chain = _chain(exc)
    names = {type(c).__name__ for c in chain}
    reason = _short(exc)
    if isinstance(exc, (asyncio.TimeoutError, litellm.Timeout)) or names & _TIMEOUT:
        return Failure("timeout", reason, True)
    if isinstance(exc, (litellm.AuthenticationError, litellm.PermissionDeniedError)):
        where = f"the key in ${key_variable}" if key_variable else "the API key"
        return Failure("auth", f"the server rejected {where}: {reason}", False)
    connect = [c for c in chain if isinstance(c, ConnectionError) or type(c).__name__ in _CONNECT]
    if connect:
        return Failure("unreachable", _short(connect[-1]), True)
    if any(isinstance(c, json.JSONDecodeError) for c in chain):
        return Failure("bad_reply", f"the reply is not JSON: {reason}", False)
    status = _status(exc)
    if isinstance(exc, litellm.RateLimitError) or status == 429:
        return Failure("rate_limited", reason, True, _retry_after(exc))
    if isinstance(exc, (litellm.InternalServerError, litellm.ServiceUnavailableError,
                        litellm.BadGatewayError)) or (status is not None and status >= 500):
        return Failure("server_error", f"HTTP {status or '5xx'}: {reason}", True, _retry_after(exc))
    if status in (401, 403):
        where = f"the key in ${key_variable}" if key_variable else "the API key"
        return Failure("auth", f"the server rejected {where}: {reason}", False)
    if isinstance(exc, (litellm.APIResponseValidationError, litellm.APIConnectionError)):
        return Failure("bad_reply", reason, False)  # litellm's wrapper of an unreadable reply
    if status is not None and 400 <= status < 500 or isinstance(exc, litellm.BadRequestError):
        return Failure("bad_request", f"HTTP {status or '4xx'}: {reason}", False)
    return Failure("error", f"{type(exc).__name__}: {reason}", False)
