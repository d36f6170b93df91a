"""``litellm``: any model litellm can call, local or remote, through the shared call path.

API keys are read from the environment only (``api_key_env`` names the variable); they never
reach a log, an error message, a cache key or an output file. A missing key is an error when
the backend is built, naming the variable.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from .calls import NO_KEY, CallConfig, LiteLLMCaller

__all__ = ["LiteLLMBackend", "LiteLLMConfig"]

log = logging.getLogger(__name__)


@dataclass
class LiteLLMConfig(CallConfig):
    #: any model string litellm accepts: openai/gpt-4o-mini, anthropic/…, ollama/llama3,
    #: hosted_vllm/<name> (with api_base)
    model: str = "openai/gpt-4o-mini"
    #: the server's base URL (e.g. http://localhost:11434 for ollama); None: the provider's
    api_base: Optional[str] = None
    #: the NAME of the environment variable holding the API key (never the key itself);
    #: None: the provider's usual variable (OPENAI_API_KEY, ANTHROPIC_API_KEY, …)
    api_key_env: Optional[str] = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.model.strip():
            raise ValueError("model must name a model, e.g. openai/gpt-4o-mini")
        if self.api_key_env is not None and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.api_key_env):
            raise ValueError("api_key_env must be the NAME of an environment variable (letters, "
                             "digits, _), not the key itself")


def _is_secret_name(name: str) -> bool:
    return bool(re.search(r"(KEY|TOKEN|SECRET|CREDENTIAL|PASSWORD)", name.upper()))


class LiteLLMBackend(LiteLLMCaller):
    """``litellm``: any model litellm can call, local or remote."""

    Config = LiteLLMConfig

    def __init__(self, config: LiteLLMConfig, context) -> None:
        super().__init__(config, context)
        self.model = config.model
        self.model_id = config.model
        self._api_base = config.api_base or None
        self._api_key, self._key_variable = self._find_key(config)

    def _find_key(self, cfg: LiteLLMConfig) -> tuple[str | None, str | None]:
        """The API key (from the environment only) and the variable it came from."""
        if cfg.api_key_env:
            value = os.environ.get(cfg.api_key_env, "")
            if not value.strip():
                raise ValueError(f"the environment variable {cfg.api_key_env} (named by "
                                 f"api_key_env) is not set or empty; export it with the API key "
                                 f"for {cfg.model}")
            return value.strip(), cfg.api_key_env
        try:
            env = self._litellm.validate_environment(model=cfg.model, api_base=cfg.api_base)
        except Exception as exc:  # an unknown provider: let the first call say what is wrong
            log.debug("litellm could not check the environment for %s: %s", cfg.model, exc)
            env = {}
        missing = [v for v in env.get("missing_keys") or [] if _is_secret_name(v)]
        if not missing:
            # litellm reads the provider's usual variable itself; name it in auth errors
            usual = f"{cfg.model.split('/', 1)[0].upper()}_API_KEY"
            return None, usual if os.environ.get(usual) else None
        if cfg.api_base:  # a self-hosted server (vLLM, llama.cpp, LM Studio) usually needs none
            log.info("no %s set; calling %s at %s without an API key", "/".join(missing),
                     cfg.model, cfg.api_base)
            return NO_KEY, None
        raise ValueError(f"{cfg.model} needs the environment variable {' or '.join(missing)}, which "
                         f"is not set; export the API key there, or name the variable that holds "
                         f"it with llm_backend.api_key_env=<NAME>")

    @classmethod
    def contract_example(cls, workdir: Path) -> dict[str, Any]:
        """For contract checks without network: a closed port on 127.0.0.1, so every call comes
        back at once as ``Completion(error="unreachable: …")``."""
        from oslkit.net import free_port

        return {"model": "openai/contract-check", "api_base": f"http://127.0.0.1:{free_port()}/v1",
                "max_retries": 0, "timeout_s": 5.0, "cache": False}
