"""``scripted``: a deterministic LLM backend for tests of the code around the LLM.

It never calls a model. ``mode=cycle`` answers request i of the run with ``replies[i mod n]``;
``mode=threshold`` reads the first number after "concentration" in the last user message and
answers ``#### 0`` above ``threshold`` and ``#### 1`` otherwise (a moth rule spoken as text).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import Enum
from typing import List, Sequence

from oslkit.interfaces import LLMBackend
from oslkit.types import ChatRequest, Completion

_CONC = re.compile(r"concentration[^0-9\-]*(-?\d+(?:\.\d+)?)", re.IGNORECASE)


class ScriptMode(str, Enum):
    cycle = "cycle"
    threshold = "threshold"


@dataclass
class ScriptedConfig:
    mode: ScriptMode = ScriptMode.cycle
    replies: List[str] = field(default_factory=lambda: ["Moving across the wind. Response to user:#### 1"])
    threshold: float = 1.0

    def __post_init__(self) -> None:
        if self.mode == ScriptMode.cycle and not self.replies:
            raise ValueError("replies must hold at least one reply in mode=cycle")


class ScriptedLLMBackend(LLMBackend):
    Config = ScriptedConfig

    def __init__(self, config: ScriptedConfig, context) -> None:
        super().__init__(config, context)
        self.calls = 0
        self.requests: list[ChatRequest] = []

    def _reply(self, request: ChatRequest) -> str:
        if self.config.mode == ScriptMode.cycle:
            return self.config.replies[self.calls % len(self.config.replies)]
        last = next((m["content"] for m in reversed(request.messages) if m["role"] == "user"), "")
        m = _CONC.search(last)
        c = float(m.group(1)) if m else 0.0
        return f"The concentration is {c:g}. Response to user:#### {0 if c > self.config.threshold else 1}"

    async def acomplete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        out = []
        for request in requests:
            text = self._reply(request)
            self.calls += 1
            self.requests.append(request)
            out.append(Completion(text=text, prompt_tokens=sum(len(m["content"].split()) for m in request.messages),
                                  completion_tokens=len(text.split())))
        return out
