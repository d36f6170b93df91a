"""``none`` options for the stages a policy may not need: no encoder, no memory, no LLM."""

from __future__ import annotations

from typing import Sequence

from oslkit import hookimpl
from oslkit.errors import ConfigError
from oslkit.interfaces import Encoder, LLMBackend, Retriever
from oslkit.types import ChatRequest, Completion, Encoded, Observation, Retrieved


class NoneEncoder(Encoder):
    """Encodes nothing: policies that read the observation directly (moth, DQN) need no more."""

    def encode(self, obs: Observation) -> Encoded:
        return Encoded()


class NoneRetriever(Retriever):
    """An empty memory: every robot gets zero experiences."""

    def retrieve(self, encoded: Encoded, k: int | None = None) -> Retrieved:
        n = len(encoded.texts) if encoded.texts is not None else (
            len(encoded.features) if encoded.features is not None else 0)
        return Retrieved.empty(n)


class NoneLLMBackend(LLMBackend):
    """No language model. Asking it for a completion is a configuration mistake."""

    async def acomplete(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        raise ConfigError("this policy needs a language model but llm_backend=none; choose one, "
                          "e.g. llm_backend=litellm llm_backend.model=openai/gpt-4o-mini")


@hookimpl
def register_encoders(register):
    register("none", NoneEncoder)


@hookimpl
def register_retrievers(register):
    register("none", NoneRetriever)


@hookimpl
def register_llm_backends(register):
    register("none", NoneLLMBackend)
