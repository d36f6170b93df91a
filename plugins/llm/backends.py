"""LLM backends reached through litellm: ``litellm`` (any model) and ``smollm2`` (offline).

This module only gathers their public names in one place, for code and docs that import them
from here; each concern has its own module:

==========================  ==================================================================
module                      what it holds
==========================  ==================================================================
:mod:`.calls`               :class:`CallConfig`, the event-loop thread and the shared caller
                            (timeouts, retries, backoff, concurrency, cache); ``import_litellm``
:mod:`.failures`            the fault kinds (their table), :class:`Failure`, ``classify_error``
:mod:`.litellm_backend`     :class:`LiteLLMConfig`, :class:`LiteLLMBackend` (``litellm``)
:mod:`.local`               :class:`LocalConfig`, :class:`LocalLLMBackend` (``smollm2``)
:mod:`.server`              the llama-cpp-python server processes ``smollm2`` starts
==========================  ==================================================================
"""

from __future__ import annotations

from .calls import CACHE_FOLDER, NO_KEY, CallConfig, import_litellm
from .failures import Failure, classify_error
from .litellm_backend import LiteLLMBackend, LiteLLMConfig
from .local import MAX_AUTO_REPLICAS, PAPER_ANSWER_GRAMMAR, LocalConfig, LocalLLMBackend

__all__ = ["CallConfig", "LiteLLMBackend", "LiteLLMConfig", "LocalLLMBackend", "LocalConfig",
           "classify_error", "import_litellm",
           "CACHE_FOLDER", "Failure", "MAX_AUTO_REPLICAS", "NO_KEY", "PAPER_ANSWER_GRAMMAR"]
