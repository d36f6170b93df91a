"""Reading an action out of an LLM reply, robustly and safely.

Accepted, in this order (the last occurrence of a form wins, because models reason first and
answer at the end):

1. the paper's format: ``Response to user:#### 0`` (any ``#### <id>``);
2. JSON: ``{"action": 1, ...}`` (parsed with :func:`json.loads`, never evaluated);
3. a label: ``Action: 1``, ``answer = 0``, ``Decision: (1)``, ``the action of 1`` (SmolLM2's habit);
4. a bare id: the whole reply is ``0`` or ``1`` (with punctuation);
5. a phrase: "against the wind" / "upwind" / "surge" → 0, "across the wind" / "crosswind" /
   "cast" → 1 (only when exactly one of the two meanings is mentioned).

Anything else — including an id outside the allowed set — decodes to ``None``; the policy then
re-asks a bounded number of times and finally uses its configured fallback.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Iterable

__all__ = ["DecodeResult", "decode_action"]

_PAPER = re.compile(r"####\s*\(?\s*(-?\d+)")
_LABEL = re.compile(r"\b(?:action|answer|decision|choice)\s*(?:id)?\s*(?:is|of|[:=])?\s*[\(\[\"'*]*\s*(-?\d+)\b",
                    re.IGNORECASE)
_BARE = re.compile(r"^\s*[(\[\"'*]*\s*(-?\d+)\s*[)\]\"'*.!]*\s*$")
_DECODER = json.JSONDecoder()
_MAX_JSON_STARTS = 64  # bound the scan on long, brace-heavy replies
_PHRASES = {
    0: re.compile(r"\b(?:against the wind|upwind|into the wind|surge|surging)\b", re.IGNORECASE),
    1: re.compile(r"\b(?:across the wind|crosswind|cross-wind|perpendicular to the wind|cast|casting)\b",
                  re.IGNORECASE),
}


@dataclass(frozen=True)
class DecodeResult:
    """``action`` is an allowed id, or None; ``method`` says which form matched (or why not)."""

    action: int | None
    method: str


def _allowed(value: str | int, allowed: frozenset[int]) -> int | None:
    try:
        action = int(value)
    except (TypeError, ValueError):
        return None
    return action if action in allowed else None


def _json_objects(text: str):
    """JSON objects embedded in ``text``, last first (``json`` parsing only, never evaluation)."""
    starts = [i for i, ch in enumerate(text) if ch == "{"][-_MAX_JSON_STARTS:]
    for start in reversed(starts):
        try:
            data, _ = _DECODER.raw_decode(text, start)
        except (ValueError, RecursionError):
            continue
        yield data


def decode_action(reply: str, allowed: Iterable[int] = (0, 1)) -> DecodeResult:
    """Decode ``reply`` to one of the ``allowed`` action ids (see the module docs)."""
    ok = frozenset(int(a) for a in allowed)
    if not isinstance(reply, str) or not reply.strip():
        return DecodeResult(None, "empty")
    text = reply.strip()
    for method, pattern in (("paper", _PAPER),):
        hits = pattern.findall(text)
        if hits:
            action = _allowed(hits[-1], ok)
            return DecodeResult(action, method if action is not None else f"{method}: id {hits[-1]} not allowed")
    for data in _json_objects(text):
        if isinstance(data, dict) and "action" in data and not isinstance(data["action"], (bool, float, list, dict)):
            action = _allowed(data["action"], ok)
            return DecodeResult(action, "json" if action is not None else f"json: id {data['action']!r} not allowed")
    hits = _LABEL.findall(text)
    if hits:
        action = _allowed(hits[-1], ok)
        return DecodeResult(action, "label" if action is not None else f"label: id {hits[-1]} not allowed")
    bare = _BARE.match(text)
    if bare:
        action = _allowed(bare.group(1), ok)
        return DecodeResult(action, "bare" if action is not None else f"bare: id {bare.group(1)} not allowed")
    meant = [a for a, pattern in _PHRASES.items() if pattern.search(text) and a in ok]
    if len(meant) == 1:
        return DecodeResult(meant[0], "phrase")
    return DecodeResult(None, "ambiguous phrase" if meant else "no action found")
