"""``llm``: the knowledge-driven LLM policy (paper Sec. 3.2).

Per step and robot: the scenario description (encoder) and the k most similar experiences
(retriever) become a chat prompt (:mod:`.prompts`); the configured LLM backend answers the whole
batch concurrently; :func:`.decoder.decode_action` reads the action. An unreadable reply is
re-asked up to ``max_reasks`` times, then the robot takes ``fallback_action``; so does a robot
whose call failed (after the backend's own retries), and ``max_consecutive_errors`` failed calls
in a row stop the run (:class:`oslkit.errors.ServiceError`) rather than let the fallback make
its results. Every fallback
is counted per trial (``fallback`` in trials.csv) and logged with the raw reply; only action ids
0 and 1 can leave this policy. Everything the decision was made from goes into
``Decision.info``, which the decision recorder writes to ``decisions.jsonl``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from oslkit.errors import ServiceError
from oslkit.interfaces import LLMBackend, Policy
from oslkit.types import WIND_RELATIVE, ChatRequest, Completion, Decision, Encoded, Observation, Retrieved

from .decoder import decode_action
from .prompts import PAPER_ENVIRONMENT, PromptConfig, build_messages

log = logging.getLogger(__name__)

ALLOWED = (0, 1)  # the paper's two actions: surge, cast
REASK = ("I could not read an action in your reply. Answer with exactly one line: "
         "'Response to user:#### 0' or 'Response to user:#### 1'.")


@dataclass
class LLMPolicyConfig:
    prompt: PromptConfig = field(default_factory=PromptConfig)
    temperature: float = 0.0
    max_tokens: int = 160
    #: how many times an unreadable reply is asked again before falling back
    max_reasks: int = 1
    reask: str = REASK
    #: the action of a robot whose replies could not be read (1 = cast, the safe exploratory move)
    fallback_action: int = 1
    #: stop the run when this many LLM calls in a row have failed (the backend unreachable,
    #: timing out, refusing the key … after its own retries; unreadable replies do not count),
    #: rather than report results the fallback action made. 0: never stop.
    max_consecutive_errors: int = 5

    def __post_init__(self) -> None:
        if self.fallback_action not in ALLOWED:
            raise ValueError(f"fallback_action must be 0 (surge) or 1 (cast); got {self.fallback_action}")
        if self.max_consecutive_errors < 0:
            raise ValueError(f"max_consecutive_errors must be ≥ 0 (0: never stop); got "
                             f"{self.max_consecutive_errors}")
        if self.max_reasks < 0:
            raise ValueError(f"max_reasks must be ≥ 0; got {self.max_reasks}")
        if self.max_tokens < 1:
            raise ValueError(f"max_tokens must be ≥ 1; got {self.max_tokens}")
        if not 0.0 <= self.temperature <= 2.0:
            raise ValueError(f"temperature must be in [0, 2]; got {self.temperature}")


def retrieved_record(retrieved: Retrieved, b: int) -> list[dict[str, Any]]:
    """Robot b's retrieved experiences, as recorded: scenario, action, similarity score."""
    exps = retrieved.experiences[b] if b < len(retrieved.experiences) else []
    scores = retrieved.scores[b] if b < len(retrieved.scores) else []
    return [{"scenario": e.scenario, "action": int(e.action), "score": float(s)}
            for e, s in zip(exps, scores)]


class LLMPolicy(Policy):
    """Asks the configured ``llm_backend`` for every robot's action, concurrently."""

    Config = LLMPolicyConfig
    action_set = WIND_RELATIVE
    requires = ("encoder", "llm_backend")
    #: what oslkit.testing.check_registered checks this policy with
    contract_slots = {"encoder": "scenario", "llm_backend": "scripted"}

    def __init__(self, config: LLMPolicyConfig, context) -> None:
        super().__init__(config, context)
        self.backend: LLMBackend = context.component("llm_backend")
        # the setup the prompt describes: the world's words (the arena is no wind tunnel)
        try:
            world = context.component("world")
        except (LookupError, AttributeError):  # built on its own, outside a run
            world = None
        self.environment: str = getattr(world, "environment", None) or PAPER_ENVIRONMENT
        #: LLM calls that failed in a row, across steps and episodes of the run
        self.consecutive_errors = 0

    def _ask(self, requests: Sequence[ChatRequest]) -> list[Completion]:
        answers = self.backend.complete(list(requests))
        self._count_errors(answers)
        return answers

    def _count_errors(self, answers: Sequence[Completion]) -> None:
        """Raise ServiceError once ``max_consecutive_errors`` calls in a row have failed."""
        limit = self.config.max_consecutive_errors
        for answer in answers:
            self.consecutive_errors = self.consecutive_errors + 1 if answer.error else 0
            if limit and self.consecutive_errors >= limit:
                raise ServiceError(
                    f"the LLM backend {getattr(self.backend, 'name', '?')!r} failed "
                    f"{self.consecutive_errors} calls in a row (last: {answer.error}); stopping "
                    f"the run rather than report decisions the fallback action made. Check that "
                    f"the model server is running and reachable (llm_backend.api_base, "
                    f"llm_backend.model, the API key variable); "
                    f"policy.max_consecutive_errors={limit} sets how many failures stop a run "
                    f"(0: never)")

    def decide(self, obs: Observation, encoded: Encoded, retrieved: Retrieved) -> Decision:
        if encoded.texts is None:
            raise ValueError("policy 'llm' needs scenario texts: set encoder=scenario")
        n = obs.batch_size
        cfg = self.config
        params = {"temperature": cfg.temperature, "max_tokens": cfg.max_tokens}
        chats = [build_messages(encoded.texts[b], retrieved.experiences[b] if retrieved.experiences else [],
                                cfg.prompt, self.environment) for b in range(n)]
        replies: list[list[str]] = [[] for _ in range(n)]
        methods = ["" for _ in range(n)]
        errors: list[str | None] = [None] * n
        latency = np.zeros(n)
        prompt_tokens = np.zeros(n, dtype=np.int64)
        completion_tokens = np.zeros(n, dtype=np.int64)
        actions = np.full(n, -1, dtype=np.int64)
        conversations = [list(c) for c in chats]
        pending = list(range(n))
        for attempt in range(cfg.max_reasks + 1):
            if not pending:
                break
            answers = self._ask([ChatRequest(conversations[b], params) for b in pending])
            still = []
            for b, answer in zip(pending, answers):
                latency[b] += answer.latency_s
                prompt_tokens[b] += answer.prompt_tokens
                completion_tokens[b] += answer.completion_tokens
                replies[b].append(answer.text)
                errors[b] = answer.error
                result = decode_action(answer.text, ALLOWED)
                methods[b] = result.method if answer.error is None else f"error: {answer.error}"
                if result.action is not None:
                    actions[b] = result.action
                    continue
                if answer.error is not None:
                    continue  # the backend has retried already; a re-ask would be one more try
                still.append(b)
                if attempt < cfg.max_reasks:
                    conversations[b] = conversations[b] + [
                        {"role": "assistant", "content": answer.text},
                        {"role": "user", "content": cfg.reask}]
            pending = still
        fallback = actions < 0
        for b in np.flatnonzero(fallback):
            log.warning("step %d, robot %d: no readable action after %d tries (%s); using the "
                        "fallback action %d. Last reply: %r", obs.step, int(obs.agent_ids[b]),
                        len(replies[b]), methods[b], cfg.fallback_action, replies[b][-1][:500])
        actions[fallback] = cfg.fallback_action
        info = {
            "fallback": fallback,
            "reasks": np.array([len(r) - 1 for r in replies]),
            "latency_s": latency,
            "prompt_tokens": prompt_tokens,
            "completion_tokens": completion_tokens,
            "scenario": list(encoded.texts),
            "retrieved": [retrieved_record(retrieved, b) for b in range(n)],
            "prompt": chats,
            "replies": replies,
            "decoded_by": methods,
            "llm_error": errors,
        }
        return Decision(actions, WIND_RELATIVE, info)


@dataclass
class KNNPolicyConfig:
    #: weight each retrieved experience's vote by its similarity score (else one vote each)
    weighted: bool = True
    #: the action when nothing was retrieved
    fallback_action: int = 1

    def __post_init__(self) -> None:
        if self.fallback_action not in ALLOWED:
            raise ValueError(f"fallback_action must be 0 (surge) or 1 (cast); got {self.fallback_action}")


class KNNPolicy(Policy):
    """The memory alone decides: the (similarity-weighted) majority action of the top-k retrieved
    experiences, ties broken by the most similar one. An ablation of the LLM policy."""

    Config = KNNPolicyConfig
    action_set = WIND_RELATIVE
    requires = ("encoder", "retriever")
    contract_slots = {"encoder": "scenario"}

    def decide(self, obs: Observation, encoded: Encoded, retrieved: Retrieved) -> Decision:
        n = obs.batch_size
        k = max((len(e) for e in retrieved.experiences), default=0)
        acts = np.full((n, max(k, 1)), -1, dtype=np.int64)
        weights = np.zeros((n, max(k, 1)))
        for b, (exps, scores) in enumerate(zip(retrieved.experiences, retrieved.scores)):
            acts[b, : len(exps)] = [e.action for e in exps]  # ≤ k items per robot
            weights[b, : len(exps)] = scores if self.config.weighted else 1.0
        valid = np.isin(acts, ALLOWED)
        votes = np.stack([np.where(valid & (acts == a), weights, 0.0).sum(1) for a in ALLOWED], 1)
        top1 = np.where(valid[:, 0], acts[:, 0], self.config.fallback_action)
        choice = np.where(votes[:, 0] > votes[:, 1], 0, np.where(votes[:, 1] > votes[:, 0], 1, top1))
        empty = ~valid.any(axis=1)
        choice = np.where(empty, self.config.fallback_action, choice)
        return Decision(choice.astype(np.int64), WIND_RELATIVE,
                        {"fallback": empty, "retrieved": [retrieved_record(retrieved, b) for b in range(n)]})
