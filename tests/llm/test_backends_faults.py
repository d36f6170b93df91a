"""Faults of the litellm path, each against real HTTP on 127.0.0.1 (litellm is not mocked).

Every fault must come back as ``Completion(error="<kind>: …")`` within a bounded time (never an
exception, never a hang), with the documented retries counted on the server side, and the LLM
policy must then fall back.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from stub_openai import Behaviour, closed_port

from oslkit.interfaces import BuildContext
from oslkit.testing import make_observation
from oslkit.types import ChatRequest, Retrieved
from oslkit_plugins.llm.litellm_backend import LiteLLMBackend
from oslkit_plugins.llm.encoder import ScenarioConfig, ScenarioEncoder
from oslkit_plugins.llm.policy import LLMPolicy, LLMPolicyConfig

FAST = dict(backoff_s=0.05, max_backoff_s=0.2, cache=False)


def requests(n: int) -> list[ChatRequest]:
    return [ChatRequest([{"role": "user", "content": f"Say {i}."}]) for i in range(n)]


def litellm_on(make_backend, api_base: str, **overrides):
    return make_backend(LiteLLMBackend, model="openai/stub", api_base=api_base, **{**FAST, **overrides})


def test_a_healthy_server_answers_every_request_in_order(make_backend, stub):
    stub.behaviour = Behaviour(text="Response to user:#### 0")
    out = litellm_on(make_backend, stub.api_base).complete(requests(3))
    assert [c.error for c in out] == [None] * 3
    assert [c.text for c in out] == ["Response to user:#### 0"] * 3
    assert all(c.prompt_tokens == 11 and c.completion_tokens == 7 for c in out)
    assert sorted(r["messages"][0]["content"] for r in stub.requests) == ["Say 0.", "Say 1.", "Say 2."]


def test_an_unreachable_server_is_an_error_after_the_retries(make_backend):
    backend = litellm_on(make_backend, f"http://127.0.0.1:{closed_port()}/v1", max_retries=2)
    t0 = time.monotonic()
    out = backend.complete(requests(2))
    assert time.monotonic() - t0 < backend.config.deadline_s
    assert all(c.error.startswith("unreachable:") and "after 3 attempts" in c.error for c in out)
    assert all(c.text == "" for c in out)
    assert backend.calls == 2 * 3


def test_a_timeout_is_retried_then_reported(make_backend, stub):
    stub.behaviour = Behaviour(delay_s=3.0)
    backend = litellm_on(make_backend, stub.api_base, timeout_s=0.4, max_retries=1)
    t0 = time.monotonic()
    out = backend.complete(requests(2))
    elapsed = time.monotonic() - t0
    assert [c.error for c in out] == ["timeout: no reply within 0.4 s (after 2 attempts)"] * 2
    assert elapsed < 3.0  # the server would have answered after 3 s: the client gave up first
    assert stub.count == 4  # 2 requests × 2 attempts reached the server


@pytest.mark.parametrize("status,kind", [(429, "rate_limited"), (500, "server_error"),
                                         (503, "server_error")])
def test_rate_limits_and_server_errors_are_retried_with_backoff(make_backend, stub, status, kind):
    stub.behaviour = Behaviour(status=status)
    backend = litellm_on(make_backend, stub.api_base, max_retries=2)
    out = backend.complete(requests(2))
    assert all(c.error.startswith(f"{kind}:") and "after 3 attempts" in c.error for c in out)
    assert stub.count == 2 * 3


def test_a_transient_500_recovers_on_retry(make_backend, stub):
    stub.behaviour = Behaviour(status=500, fail_times=1, text="Response to user:#### 1")
    out = litellm_on(make_backend, stub.api_base, max_retries=2).complete(requests(1))
    assert out[0].error is None and out[0].text.endswith("#### 1")
    assert stub.count == 2


def test_retry_after_is_honoured_up_to_the_cap(make_backend, stub):
    stub.behaviour = Behaviour(status=429, fail_times=1, retry_after="0.6")
    backend = litellm_on(make_backend, stub.api_base, max_retries=1, backoff_s=0.01, max_backoff_s=5.0)
    t0 = time.monotonic()
    out = backend.complete(requests(1))
    assert out[0].error is None
    assert time.monotonic() - t0 >= 0.6  # waited what the server asked, not the 0.01 s backoff
    assert stub.count == 2


def test_a_rejected_key_is_not_retried_and_names_the_variable(make_backend, stub, monkeypatch):
    monkeypatch.setenv("OSLKIT_TEST_KEY", "sk-test-secret-value-123")
    stub.behaviour = Behaviour(status=401)
    backend = litellm_on(make_backend, stub.api_base, api_key_env="OSLKIT_TEST_KEY", max_retries=3)
    out = backend.complete(requests(2))
    assert all(c.error.startswith("auth:") and "$OSLKIT_TEST_KEY" in c.error for c in out)
    assert all("sk-test-secret-value-123" not in c.error for c in out)
    assert stub.count == 2  # no retry: the same key would be rejected again
    assert stub.headers[0]["authorization"] == "Bearer sk-test-secret-value-123"  # it was sent


def test_a_reply_that_is_not_json_is_a_bad_reply(make_backend, stub):
    stub.behaviour = Behaviour(raw_body=b"lorem ipsum")
    out = litellm_on(make_backend, stub.api_base, max_retries=2).complete(requests(1))
    assert out[0].error.startswith("bad_reply:")
    assert stub.count == 1


def test_the_async_api_gives_the_same_answers(make_backend, stub):
    import asyncio

    backend = litellm_on(make_backend, stub.api_base)
    out = asyncio.run(backend.acomplete(requests(2)))
    again = asyncio.run(backend.acomplete(requests(2)))  # a second event loop works as well
    assert [c.text for c in out] == [c.text for c in again] == [stub.behaviour.text] * 2


# ------------------------------------------------------------------ the policy falls back
def decide_with(backend, n: int = 3, **policy):
    encoder = ScenarioEncoder(ScenarioConfig(), BuildContext(slot="encoder", rng=np.random.default_rng(0)))
    ctx = BuildContext(slot="policy", rng=np.random.default_rng(0), components={"llm_backend": backend})
    llm = LLMPolicy(LLMPolicyConfig(**policy), ctx)
    obs = make_observation(n)
    llm.reset(n)
    return llm.decide(obs, encoder.encode(obs), Retrieved.empty(n))


@pytest.mark.parametrize("reply", ["", "lorem ipsum dolor sit amet"])
def test_an_empty_or_garbage_reply_is_re_asked_then_falls_back(make_backend, stub, reply):
    stub.behaviour = Behaviour(text=reply)
    backend = litellm_on(make_backend, stub.api_base)
    d = decide_with(backend, n=3, max_reasks=1, fallback_action=1)
    assert d.info["fallback"].tolist() == [True] * 3
    assert d.info["reasks"].tolist() == [1] * 3
    assert d.actions.tolist() == [1] * 3
    assert stub.count == 3 * 2  # each robot asked, then re-asked once
    reask = stub.requests[-1]["messages"]
    assert reask[-2] == {"role": "assistant", "content": reply}  # the re-ask shows the reply


def test_the_policy_falls_back_when_the_server_is_down(make_backend):
    backend = litellm_on(make_backend, f"http://127.0.0.1:{closed_port()}/v1", max_retries=0)
    d = decide_with(backend, n=2, max_reasks=1, fallback_action=1)
    assert d.info["fallback"].tolist() == [True, True]
    assert all(e.startswith("unreachable:") for e in d.info["llm_error"])
    assert d.actions.tolist() == [1, 1]


def test_a_readable_reply_is_used_and_is_no_fallback(make_backend, stub):
    stub.behaviour = Behaviour(text="Against the wind. Response to user:#### 0")
    d = decide_with(litellm_on(make_backend, stub.api_base), n=2)
    assert d.actions.tolist() == [0, 0] and not d.info["fallback"].any()
    assert stub.count == 2
