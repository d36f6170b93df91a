"""The on-disk response cache: a rerun replays without calls; errors and secrets never stored."""

from __future__ import annotations

import json

from stub_openai import Behaviour

from oslkit.types import ChatRequest, Completion
from oslkit_plugins.llm.litellm_backend import LiteLLMBackend
from oslkit_plugins.llm.cache import ResponseCache, cache_key


def requests(n: int, **params) -> list[ChatRequest]:
    return [ChatRequest([{"role": "user", "content": f"Say {i}."}], params) for i in range(n)]


def backend_on(make_backend, stub, **overrides):
    return make_backend(LiteLLMBackend, model="openai/stub", api_base=stub.api_base,
                        backoff_s=0.01, **overrides)


def test_a_second_identical_batch_makes_no_request(make_backend, stub, tmp_path):
    backend = backend_on(make_backend, stub, cache_dir=str(tmp_path / "c"))
    first = backend.complete(requests(3))
    assert stub.count == 3 and not any(c.cached for c in first)
    second = backend.complete(requests(3))
    assert stub.count == 3  # replayed from disk
    assert [c.text for c in second] == [c.text for c in first]
    assert all(c.cached and c.latency_s == 0.0 for c in second)
    assert [c.completion_tokens for c in second] == [c.completion_tokens for c in first]
    assert len(ResponseCache(tmp_path / "c")) == 3


def test_a_new_backend_replays_what_an_earlier_run_stored(make_backend, stub, tmp_path):
    backend_on(make_backend, stub, cache_dir=str(tmp_path / "c")).complete(requests(2))
    rerun = backend_on(make_backend, stub, cache_dir=str(tmp_path / "c")).complete(requests(2))
    assert stub.count == 2 and all(c.cached for c in rerun)


def test_the_cache_defaults_to_the_run_cache_dir(make_backend, stub, llm_context):
    backend_on(make_backend, stub).complete(requests(1))
    assert len(ResponseCache(llm_context.cache_dir / "llm_responses")) == 1


def test_cache_false_always_calls(make_backend, stub, tmp_path):
    backend = backend_on(make_backend, stub, cache=False, cache_dir=str(tmp_path / "c"))
    backend.complete(requests(2))
    backend.complete(requests(2))
    assert stub.count == 4
    assert not (tmp_path / "c").exists()


def test_other_params_or_another_model_miss(make_backend, stub, tmp_path):
    backend = backend_on(make_backend, stub, cache_dir=str(tmp_path / "c"))
    backend.complete(requests(1))
    backend.complete(requests(1, temperature=0.7))
    assert stub.count == 2
    other = make_backend(LiteLLMBackend, model="openai/other", api_base=stub.api_base,
                         cache_dir=str(tmp_path / "c"))
    other.complete(requests(1))
    assert stub.count == 3


def test_errors_are_never_cached(make_backend, stub, tmp_path):
    stub.behaviour = Behaviour(status=500)
    backend = backend_on(make_backend, stub, max_retries=0, cache_dir=str(tmp_path / "c"))
    assert backend.complete(requests(1))[0].error.startswith("server_error")
    stub.behaviour = Behaviour(text="Response to user:#### 1")
    out = backend.complete(requests(1))
    assert out[0].error is None and not out[0].cached and stub.count == 2


def test_the_key_stays_out_of_cache_keys_and_files(make_backend, stub, tmp_path, monkeypatch):
    secret = "sk-cache-secret-987654"
    monkeypatch.setenv("OSLKIT_TEST_CACHE_KEY", secret)
    backend = backend_on(make_backend, stub, api_key_env="OSLKIT_TEST_CACHE_KEY",
                         cache_dir=str(tmp_path / "c"))
    backend.complete(requests(2))
    files = list((tmp_path / "c").rglob("*.json"))
    assert len(files) == 2
    for f in files:
        assert secret not in f.read_text() and secret not in f.name
    # a secret in the params (a mistake) does not change the key either
    msgs = [{"role": "user", "content": "x"}]
    assert cache_key("m", msgs, {"api_key": "a", "temperature": 0}) == cache_key("m", msgs, {"temperature": 0})
    assert cache_key("m", msgs, {"max_tokens": 5}) != cache_key("m", msgs, {"max_tokens": 6})


def test_a_damaged_entry_is_a_miss_and_is_rewritten(tmp_path):
    cache = ResponseCache(tmp_path)
    key = cache_key("m", [{"role": "user", "content": "x"}], {})
    cache.put(key, "m", Completion("hello", prompt_tokens=3, completion_tokens=1))
    path = next(tmp_path.rglob("*.json"))
    path.write_text("{not json")
    assert cache.get(key) is None
    cache.put(key, "m", Completion("again"))
    assert cache.get(key).text == "again"
    assert json.loads(path.read_text())["text"] == "again"
    assert not list(tmp_path.rglob(".tmp-*"))  # atomic writes leave no temporary files
