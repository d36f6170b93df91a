"""A run whose LLM backend fails must stop, not pass fallback decisions off as the LLM's.

The policy counts LLM calls that failed in a row (transport errors after the backend's own
retries, not unreadable replies) and stops the run with a ServiceError at
``policy.max_consecutive_errors``; the command exits with status 3, names the backend's error and
keeps the trials that finished. Every row shows its share of fallback decisions.
"""

from __future__ import annotations

import csv

import pytest
from stub_openai import Behaviour, StubServer, closed_port

from oslkit.errors import ServiceError
from oslkit.testing import make_observation
from oslkit.types import Completion, Retrieved
from oslkit_plugins.llm.encoder import ScenarioConfig, ScenarioEncoder
from oslkit_plugins.llm.policy import LLMPolicy, LLMPolicyConfig

#: flipped_3shot without its memory (retrieval plays no part in what is tested, and building
#: the memory would take a minute)
LLM_RUN = ("policy=llm", "encoder=scenario", "plume_source.flip=true",
           "llm_backend=litellm",
           "llm_backend.model=openai/stub", "llm_backend.cache=false",
           "llm_backend.max_retries=0", "llm_backend.timeout_s=5", "output.plot=false")


class _ErrorsThenAnswers:
    """A backend that fails the calls whose index is in ``failing`` (0-based, over the run)."""

    name = "flaky"

    def __init__(self, failing: set[int]) -> None:
        self.failing, self.calls = failing, 0

    def complete(self, requests):
        out = []
        for _ in requests:
            failed = self.calls in self.failing
            out.append(Completion("", error="unreachable: connection refused") if failed
                       else Completion("Response to user:#### 0"))
            self.calls += 1
        return out


class _Ctx:
    def __init__(self, backend):
        self.backend = backend

    def component(self, slot):
        return self.backend


def _decide(policy, n: int):
    obs = make_observation(n)
    return policy.decide(obs, ScenarioEncoder(ScenarioConfig(), None).encode(obs), Retrieved.empty(n))


def test_consecutive_failures_stop_the_policy_and_a_success_resets_the_count():
    backend = _ErrorsThenAnswers(failing={0, 1, 3, 4, 5, 6})
    policy = LLMPolicy(LLMPolicyConfig(max_consecutive_errors=4, max_reasks=0), _Ctx(backend))
    d = _decide(policy, 3)  # calls 0, 1 fail, 2 answers: 2 in a row at most
    assert d.info["fallback"].tolist() == [True, True, False] and policy.consecutive_errors == 0
    with pytest.raises(ServiceError, match=r"'flaky' failed 4 calls in a row \(last: unreachable") as info:
        _decide(policy, 4)  # calls 3…6 fail
    assert "policy.max_consecutive_errors=4" in str(info.value) and info.value.exit_status == 3


def test_unreadable_replies_are_not_backend_failures():
    class Garbage(_ErrorsThenAnswers):
        def complete(self, requests):
            self.calls += len(requests)
            return [Completion("lorem ipsum") for _ in requests]

    policy = LLMPolicy(LLMPolicyConfig(max_consecutive_errors=2, max_reasks=1), _Ctx(Garbage(set())))
    d = _decide(policy, 5)  # 10 unreadable replies: every robot falls back, nothing stops
    assert d.info["fallback"].all() and policy.consecutive_errors == 0


def test_zero_never_stops():
    policy = LLMPolicy(LLMPolicyConfig(max_consecutive_errors=0, max_reasks=0),
                       _Ctx(_ErrorsThenAnswers(failing=set(range(100)))))
    assert _decide(policy, 20).info["fallback"].all()
    with pytest.raises(ValueError, match="max_consecutive_errors must be ≥ 0"):
        LLMPolicyConfig(max_consecutive_errors=-1)


def test_a_dead_backend_stops_the_run_with_a_clear_error(run_cli, tmp_path):
    run_dir = tmp_path / "run"
    status, out, err = run_cli(*LLM_RUN, "episode.trials=1",
                               f"llm_backend.api_base=http://127.0.0.1:{closed_port()}/v1",
                               f"hydra.run.dir={run_dir}")
    assert status == 3, err
    assert "Traceback" not in out + err
    text = out + err  # the log goes to stdout, as Hydra's job logging does
    assert "failed 5 calls in a row" in text and "unreachable" in text
    assert "policy.max_consecutive_errors" in text
    assert "success rate" not in out + err  # no results row for a run the fallback made


@pytest.mark.slow  # the same exit and message from the start: test_a_dead_backend_…
def test_a_backend_that_dies_mid_run_keeps_the_finished_trials(run_cli, tmp_path):
    # trial 0 starts next to the source and ends (surging upwind) while the server answers;
    # the server then fails every request, and trial 1 (batch size 1) stops the run
    server = StubServer(Behaviour(text="Upwind. Response to user:#### 0", status=500,
                                  succeed_times=30)).start()
    run_dir = tmp_path / "run"
    try:
        status, out, err = run_cli(*LLM_RUN, "episode.trials=3", "episode.batch_size=1",
                                   "episode.decision_period_steps=1", "episode.start.mode=fixed",
                                   "episode.start.positions=[[12,12],[150,-40],[150,40]]",
                                   "llm_backend.max_retries=0", f"llm_backend.api_base={server.api_base}",
                                   f"hydra.run.dir={run_dir}")
    finally:
        server.stop()
    assert status == 3, err
    assert "server_error" in out + err and "1 of 3 trials had finished and are kept" in out + err
    rows = list(csv.DictReader(open(run_dir / "trials.csv", encoding="utf-8")))
    assert [r["trial"] for r in rows] == ["0"] and int(rows[0]["steps"]) < 30
    assert rows[0]["fallback"] == "0" and int(rows[0]["decisions"]) == int(rows[0]["steps"])
    summary = (run_dir / "summary.md").read_text(encoding="utf-8")
    assert f"0/{rows[0]['decisions']} = 0%" in summary


def test_fallback_share_is_in_the_printed_table_and_the_summaries(run_cli, tmp_path):
    # every reply unreadable: every decision is the fallback, and the row says so
    run_dir = tmp_path / "run"
    status, out, err = run_cli("policy=llm", "encoder=scenario", "llm_backend=scripted",
                               "llm_backend.replies=[lorem]", "policy.max_reasks=0",
                               "episode.trials=2", "output.plot=false", f"hydra.run.dir={run_dir}")
    assert status == 0, err
    rows = list(csv.DictReader(open(run_dir / "trials.csv", encoding="utf-8")))
    decisions = sum(int(r["decisions"]) for r in rows)
    assert decisions == sum(int(r["fallback"]) for r in rows) > 0
    cell = f"{decisions}/{decisions} = 100%"
    assert "fallback decisions" in out + err and cell in out + err
    assert cell in (run_dir / "summary.md").read_text(encoding="utf-8")
    summary = next(csv.DictReader(open(run_dir / "summary.csv", encoding="utf-8")))
    assert summary["fallback_decisions"] == str(decisions) and float(summary["fallback_share"]) == 1.0
    assert "were the policy's fallback action" in out + err
