"""The Qdrant store and the ``qdrant`` retriever: top-k equals a numpy cosine top-k, k = 0,
min_score, batched queries, and the layout errors (dimension, embedder, missing collection)."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit.errors import ConfigError
from oslkit.interfaces import BuildContext
from oslkit.testing import check_retriever
from oslkit.types import Encoded, Experience
from oslkit_plugins.memory import (EmbeddingMismatchError, MissingCollectionError,
                                   QdrantConfig, QdrantRetriever, ReadOnlyMemoryError,
                                   StoreConfig, make_embedder, open_store)
from oslkit_plugins.memory.embedders import MiniLMEmbedder
from oslkit_plugins.memory.store import experience_id

from _memdata import make_experiences, scenario


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _numpy_topk(queries: np.ndarray, stored: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    sims = _unit(queries.astype(np.float64)) @ _unit(stored.astype(np.float64)).T
    order = np.argsort(-sims, axis=1, kind="stable")[:, :k]
    return order, np.take_along_axis(sims, order, axis=1)


def _retriever(**overrides) -> QdrantRetriever:
    config = QdrantConfig(**{"embedder": "hashing", "embedder_options": {"dim": 64}, **overrides})
    r = QdrantRetriever(config, BuildContext(slot="retriever", rng=np.random.default_rng(0)))
    r.name = "qdrant"
    return r


def test_search_equals_numpy_cosine_topk_on_the_same_vectors():
    rng = np.random.default_rng(1)
    stored = rng.normal(size=(300, 32)).astype(np.float32)
    queries = rng.normal(size=(10, 32)).astype(np.float32)
    exps = [Experience(f"scenario {i}", f"reasoning {i}", i % 2, {"i": i}) for i in range(300)]
    config = StoreConfig(embedder="hashing", embedder_options={"dim": 32})
    with open_store(config, embedder=make_embedder("hashing", {"dim": 32})) as store:
        store.add(exps, vectors=stored, ids=list(range(300)))
        hits = store.search(queries, k=5)
    order, scores = _numpy_topk(queries, stored, 5)
    assert [[h.id for h in row] for row in hits] == order.tolist()
    np.testing.assert_allclose([[h.score for h in row] for row in hits], scores, atol=1e-5)
    # the payload comes back whole
    assert hits[0][0].experience == exps[order[0, 0]]


def test_retriever_equals_numpy_topk_on_embedded_scenarios(experiences):
    r = _retriever()
    try:
        r.add(experiences)
        queries = [scenario(3, 90, -10, 0.41), scenario(0, 60, 11, 6.8), "wind blows toward 0"]
        out = r.retrieve(Encoded(texts=queries), k=4)
        emb = make_embedder("hashing", {"dim": 64})
        order, scores = _numpy_topk(emb.embed(queries), emb.embed([e.scenario for e in experiences]), 4)
        for b in range(len(queries)):
            assert list(out.experiences[b]) == [experiences[i] for i in order[b]]
            np.testing.assert_allclose(out.scores[b], scores[b], atol=1e-5)
            assert list(out.scores[b]) == sorted(out.scores[b], reverse=True)  # best first
    finally:
        r.close()


def test_k_zero_and_the_configured_k(experiences):
    r = _retriever(k=2)
    try:
        r.add(experiences)
        enc = Encoded(texts=[scenario(1, 2, 3, 4.0)] * 3)
        assert all(len(e) == 2 for e in r.retrieve(enc).experiences)
        empty = r.retrieve(enc, k=0)
        assert [list(e) for e in empty.experiences] == [[], [], []]
        assert [list(s) for s in empty.scores] == [[], [], []]
        assert len(r.retrieve(enc, k=50).experiences[0]) == len(experiences)  # all there are
    finally:
        r.close()


def test_min_score_filters_out_dissimilar_experiences(experiences):
    query = [experiences[0].scenario]  # identical to a stored one: similarity 1
    unfiltered = _retriever(k=6)
    try:
        unfiltered.add(experiences)
        all_scores = list(unfiltered.retrieve(Encoded(texts=query)).scores[0])
    finally:
        unfiltered.close()
    cut = float(np.median(all_scores))
    r = _retriever(k=6, min_score=cut)
    try:
        r.add(experiences)
        out = r.retrieve(Encoded(texts=query))
    finally:
        r.close()
    assert out.scores[0] and all(s >= cut for s in out.scores[0])
    assert list(out.scores[0]) == [s for s in all_scores if s >= cut]
    assert out.experiences[0][0] == experiences[0] and out.scores[0][0] == pytest.approx(1.0, abs=1e-5)


def test_a_batch_of_robots_is_one_batched_request(experiences, monkeypatch):
    r = _retriever()
    try:
        r.add(experiences)
        calls = []
        original = r.store.client.query_batch_points

        def spy(*args, **kwargs):
            calls.append(len(kwargs["requests"]))
            return original(*args, **kwargs)

        monkeypatch.setattr(r.store.client, "query_batch_points", spy)
        out = r.retrieve(Encoded(texts=[scenario(i, i, i, i / 10) for i in range(10)]))
        assert calls == [10] and len(out.experiences) == 10
    finally:
        r.close()


def test_retriever_satisfies_the_contract_check(tmp_path):
    config = QdrantConfig(**QdrantRetriever.contract_example(tmp_path))
    r = QdrantRetriever(config, BuildContext(slot="retriever", rng=np.random.default_rng(0)))
    try:
        assert r.store.count() == 5
        check_retriever(r)
    finally:
        r.close()


def test_retrieving_without_scenario_texts_says_which_encoder_to_use(hashing_store):
    r = _retriever()
    try:
        with pytest.raises(ConfigError, match="encoder=scenario"):
            r.retrieve(Encoded(features=np.zeros((2, 5))))
        assert r.retrieve(Encoded(features=np.zeros((2, 5))), k=0).experiences == [[], []]
    finally:
        r.close()


def test_same_experience_is_stored_once(experiences):
    with open_store(StoreConfig(embedder="hashing")) as store:
        store.add(experiences)
        store.add(experiences[:2])
        assert store.count() == len(experiences)
        assert {pid for pid, _, _ in store.points()} == {experience_id(e) for e in experiences}


def test_read_only_refuses_to_add(tmp_path, experiences):
    folder = tmp_path / "mem"
    with open_store(StoreConfig(path=str(folder), embedder="hashing")) as store:
        store.add(experiences)
    ro = _retriever(path=str(folder), embedder_options={}, read_only=True)
    try:
        with pytest.raises(ReadOnlyMemoryError, match="read-only"):
            ro.add(experiences[:1])
        # the read-only copy let go of the folder: a writer can open it meanwhile
        with open_store(StoreConfig(path=str(folder), embedder="hashing", lock_timeout_s=0)) as w:
            assert w.count() == len(experiences)
        assert len(ro.retrieve(Encoded(texts=[experiences[2].scenario])).experiences[0]) == 3
    finally:
        ro.close()


# ---------------------------------------------------------------------------- layout errors
def test_dimension_mismatch_names_both_dimensions_collection_and_embedder(tmp_path, experiences):
    folder = tmp_path / "mem"
    config = StoreConfig(path=str(folder), collection="moth64", embedder="hashing",
                         embedder_options={"dim": 64})
    with open_store(config) as store:
        store.add(experiences)
    with pytest.raises(EmbeddingMismatchError) as err:
        _retriever(path=str(folder), collection="moth64", embedder_options={"dim": 128})
    text = str(err.value)
    for words in ("'moth64'", "64-dimensional", "128 dimensions", "hashing", str(folder)):
        assert words in text, text


def test_a_collection_of_another_embedder_is_refused_before_loading_it(tmp_path, experiences):
    folder = tmp_path / "mem"
    with open_store(StoreConfig(path=str(folder), embedder="hashing")) as store:
        store.add(experiences)
    minilm = MiniLMEmbedder()  # not loaded: the check needs only name and dimension
    with pytest.raises(EmbeddingMismatchError, match=r"embedder 'hashing'.*minilm \(384 dimensions\)"):
        open_store(StoreConfig(path=str(folder)), embedder=minilm)
    assert minilm._model is None


def test_a_foreign_collection_with_an_unnamed_vector_is_checked_by_dimension(tmp_path):
    from qdrant_client import QdrantClient, models

    folder = tmp_path / "foreign"
    client = QdrantClient(path=str(folder))
    client.create_collection("theirs", vectors_config=models.VectorParams(
        size=16, distance=models.Distance.COSINE))
    client.close()
    config = StoreConfig(path=str(folder), collection="theirs", embedder="hashing",
                         embedder_options={"dim": 16})
    with open_store(config, embedder=make_embedder("hashing", {"dim": 16})) as store:
        store.add(make_experiences(3))
        assert store.layout.vector is None and store.count() == 3
        assert len(store.search_texts(["concentration"], 2)[0]) == 2
    with pytest.raises(EmbeddingMismatchError, match="16-dimensional.*32 dimensions"):
        open_store(config, embedder=make_embedder("hashing", {"dim": 32}))


def test_missing_collection_without_create_is_an_error_that_says_what_to_do(tmp_path, experiences):
    folder = tmp_path / "mem"
    with open_store(StoreConfig(path=str(folder), collection="other", embedder="hashing")) as s:
        s.add(experiences[:1])
    with pytest.raises(MissingCollectionError) as err:
        _retriever(path=str(folder), embedder_options={}, create_if_missing=False)
    text = str(err.value)
    assert "'experiences'" in text and "other" in text and "build_memory" in text


def test_config_checks_give_sentences():
    with pytest.raises(ValueError, match="k must be ≥ 0"):
        QdrantConfig(k=-1)
    with pytest.raises(ValueError, match=r"min_score .*\[-1, 1\]"):
        QdrantConfig(min_score=2.0)
    with pytest.raises(ValueError, match="either path .* or url"):
        QdrantConfig(path="/tmp/x", url="http://localhost:6333")
    with pytest.raises(ValueError, match="embedder 'glove' is unknown"):
        QdrantConfig(embedder="glove")
    with pytest.raises(ValueError, match="not hold the key"):
        QdrantConfig(url="http://localhost:6333", api_key_env="sk-123 secret")
    with pytest.raises(ValueError, match="import_jsonl"):
        QdrantConfig(path="/tmp/x", import_jsonl="/tmp/x.jsonl")


def test_an_export_file_seeds_a_read_only_in_memory_retriever(tmp_path):
    config = QdrantConfig(**QdrantRetriever.contract_example(tmp_path), read_only=True)
    r = QdrantRetriever(config, BuildContext(slot="retriever", rng=np.random.default_rng(0)))
    try:
        assert r.store.count() == 5
        with pytest.raises(ReadOnlyMemoryError):
            r.add(make_experiences(1))
        best = r.retrieve(Encoded(texts=["the odor concentration at the robot is 6.80"]), k=1)
        assert best.experiences[0][0].action == 0
    finally:
        r.close()
