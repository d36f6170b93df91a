"""Startup errors (a missing key names its variable; bad config values) and concurrency."""

from __future__ import annotations

import logging
import time

import pytest
from stub_openai import Behaviour

from oslkit.types import ChatRequest
from oslkit_plugins.llm.litellm_backend import LiteLLMBackend, LiteLLMConfig


def requests(n: int) -> list[ChatRequest]:
    return [ChatRequest([{"role": "user", "content": f"Say {i}."}]) for i in range(n)]


def test_a_missing_key_stops_the_cli_at_startup_naming_the_variable(run_cli, monkeypatch):
    monkeypatch.delenv("OSLKIT_TEST_MISSING_KEY", raising=False)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-must-never-be-printed-42")  # set, but not the named one
    code, stdout, stderr = run_cli(
        "policy=llm", "encoder=scenario", "llm_backend=litellm",
        "llm_backend.model=openai/gpt-4o-mini", "llm_backend.api_key_env=OSLKIT_TEST_MISSING_KEY",
        "episode.trials=1", timeout=180)
    out = stdout + stderr
    assert code == 2, out
    assert "OSLKIT_TEST_MISSING_KEY" in out and "not set" in out
    assert "Traceback" not in out
    assert "sk-must-never-be-printed-42" not in out


def test_a_missing_provider_key_names_the_provider_variable(make_backend, monkeypatch):
    monkeypatch.delenv("ANTHROPIC_API_KEY", raising=False)
    with pytest.raises(ValueError, match="ANTHROPIC_API_KEY"):
        make_backend(LiteLLMBackend, model="anthropic/claude-3-5-haiku-latest")


def test_an_empty_named_variable_is_missing_too(make_backend, monkeypatch):
    monkeypatch.setenv("OSLKIT_TEST_EMPTY_KEY", "  ")
    with pytest.raises(ValueError, match="OSLKIT_TEST_EMPTY_KEY"):
        make_backend(LiteLLMBackend, model="openai/gpt-4o-mini", api_key_env="OSLKIT_TEST_EMPTY_KEY")


@pytest.mark.parametrize("field,value,words", [
    ("timeout_s", 0, "timeout_s"), ("max_retries", -1, "max_retries"),
    ("concurrency", 0, "concurrency"), ("api_key_env", "sk-abc def", "NAME"),
])
def test_bad_values_are_rejected_with_a_sentence(field, value, words):
    with pytest.raises(ValueError, match=words):
        LiteLLMConfig(**{field: value})


def test_the_key_never_reaches_the_logs(make_backend, stub, monkeypatch, caplog):
    secret = "sk-log-secret-555555"
    monkeypatch.setenv("OSLKIT_TEST_LOG_KEY", secret)
    stub.behaviour = Behaviour(status=500)
    backend = make_backend(LiteLLMBackend, model="openai/stub", api_base=stub.api_base,
                           api_key_env="OSLKIT_TEST_LOG_KEY", max_retries=2, backoff_s=0.01,
                           cache=False)
    with caplog.at_level(logging.DEBUG):
        out = backend.complete(requests(1))
    assert out[0].error.startswith("server_error")
    assert "retry 1 of 2" in caplog.text  # the retries were logged …
    assert secret not in caplog.text and secret not in out[0].error  # … without the key


def test_a_batch_is_answered_concurrently(make_backend, stub):
    stub.behaviour = Behaviour(delay_s=1.0)
    backend = make_backend(LiteLLMBackend, model="openai/stub", api_base=stub.api_base,
                           concurrency=10, cache=False)
    t0 = time.monotonic()
    out = backend.complete(requests(10))
    elapsed = time.monotonic() - t0
    assert all(c.error is None for c in out)
    assert stub.peak_in_flight == 10  # all ten were in flight at once
    assert elapsed < 5.0  # one at a time would take ≥ 10 s


def test_concurrency_bounds_the_requests_in_flight(make_backend, stub):
    stub.behaviour = Behaviour(delay_s=0.3)
    backend = make_backend(LiteLLMBackend, model="openai/stub", api_base=stub.api_base,
                           concurrency=3, cache=False)
    out = backend.complete(requests(7))
    assert all(c.error is None for c in out)
    assert stub.peak_in_flight == 3


def test_the_local_backend_sends_its_answer_grammar(make_backend, stub):
    """The grammar reaches llama.cpp's server in the request body (litellm's extra_body),
    beside any extra_body of the user's; grammar=null sends none."""
    from oslkit_plugins.llm.local import PAPER_ANSWER_GRAMMAR, LocalLLMBackend

    backend = make_backend(LocalLLMBackend, url=stub.api_base, cache=False,
                           params={"extra_body": {"top_k": 5}})
    assert backend.complete([ChatRequest([{"role": "user", "content": "hi"}])])[0].error is None
    body = stub.requests[-1]
    assert body["grammar"] == PAPER_ANSWER_GRAMMAR and body["top_k"] == 5
    free = make_backend(LocalLLMBackend, url=stub.api_base, cache=False, grammar=None)
    assert free.complete([ChatRequest([{"role": "user", "content": "hi"}])])[0].error is None
    assert "grammar" not in stub.requests[-1]


@pytest.mark.parametrize("overrides, words", [
    ({"grammar": "  "}, "grammar must be a GBNF grammar or null"),
])
def test_bad_local_values_are_rejected(overrides, words):
    from oslkit_plugins.llm.local import LocalConfig

    with pytest.raises(ValueError, match=words):
        LocalConfig(**overrides)
