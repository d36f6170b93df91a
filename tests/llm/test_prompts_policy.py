"""Scenario encoder, prompt generator, LLM and knn policies (with the scripted backend)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from oslkit.types import Encoded, Experience, Observation, Retrieved
from oslkit_plugins.llm.encoder import DEFAULT_HINT, ScenarioConfig, ScenarioEncoder
from oslkit_plugins.llm.policy import KNNPolicy, KNNPolicyConfig, LLMPolicy, LLMPolicyConfig
from oslkit_plugins.llm.prompts import PromptConfig, build_messages
from oslkit_plugins.llm.scripted import ScriptedConfig, ScriptedLLMBackend

DATA = Path(__file__).parent / "data"


def _obs(c, x=67.0, y=11.0, u=0.5, v=0.0, step=4) -> Observation:
    c = np.atleast_1d(np.asarray(c, float))
    n = len(c)
    return Observation(step=step, time_s=float(step), agent_ids=np.arange(n),
                       position=np.tile([x, y], (n, 1)), heading_rad=np.full(n, np.pi),
                       concentration=c, concentration_norm=c / 10, wind_u=np.full(n, u),
                       wind_v=np.full(n, v))


KNOWN_MEMORY = [
    Experience("Frame 3: the robot is at position (70, 10). The odor concentration at the robot is "
               "6.10. The wind speed is 0.50 m/s and the wind blows toward 0 degrees.",
               "The concentration 6.10 is above the threshold, so the robot is inside the plume; "
               "moving against the wind leads toward the source.", 0),
    Experience("Frame 9: the robot is at position (150, -60). The odor concentration at the robot "
               "is 0.00. The wind speed is 0.50 m/s and the wind blows toward 0 degrees.",
               "There is no odor here, so the robot is outside the plume; moving across the wind "
               "searches for it.", 1),
]


def test_scenario_text_follows_the_template_and_hint_switch():
    enc = ScenarioEncoder(ScenarioConfig(), None).encode(_obs(6.8))
    assert enc.texts == ["Frame 4: the robot is at position (67, 11). The odor concentration at the "
                         "robot is 6.80. The wind speed is 0.50 m/s and the wind blows toward 0 "
                         "degrees. " + DEFAULT_HINT]
    no_hint = ScenarioEncoder(ScenarioConfig(hint=False), None).encode(_obs(6.8)).texts[0]
    assert DEFAULT_HINT not in no_hint and no_hint.endswith("0 degrees.")
    custom = ScenarioEncoder(ScenarioConfig(template="c={concentration:.1f} at ({x:.0f},{y:.0f})",
                                            hint=False), None).encode(_obs(6.8)).texts[0]
    assert custom == "c=6.8 at (67,11)"
    assert enc.features.shape == (1, 5)


def test_wind_direction_is_where_the_wind_blows_toward():
    text = ScenarioEncoder(ScenarioConfig(hint=False), None).encode(_obs(1.0, u=0.0, v=-0.5)).texts[0]
    assert "toward 270 degrees" in text


def test_bad_template_is_rejected_with_the_allowed_fields():
    with pytest.raises(ValueError, match="concentration"):
        ScenarioConfig(template="{concentraton}")


def test_prompt_for_a_known_scenario_and_memory_matches_the_stored_prompt():
    scenario = ScenarioEncoder(ScenarioConfig(), None).encode(_obs(6.8)).texts[0]
    messages = build_messages(scenario, KNOWN_MEMORY, PromptConfig())
    expected = json.loads((DATA / "expected_prompt_2shot.json").read_text(encoding="utf-8"))
    assert messages == expected


def test_prompt_structure():
    messages = build_messages("now", KNOWN_MEMORY, PromptConfig())
    assert [m["role"] for m in messages] == ["system", "user", "assistant", "user", "assistant", "user"]
    assert "0: move against the wind" in messages[0]["content"]
    assert "1: move across the wind" in messages[0]["content"]
    assert messages[2]["content"].endswith("Response to user:#### 0")
    assert messages[4]["content"].endswith("Response to user:#### 1")
    assert messages[-1]["content"].startswith("now\n")
    assert len(build_messages("now", [], PromptConfig())) == 2  # 0-shot


class _Ctx:
    def __init__(self, backend):
        self.backend = backend

    def component(self, slot):
        return self.backend


def _policy(replies, **cfg):
    backend = ScriptedLLMBackend(ScriptedConfig(replies=list(replies)), None)
    return LLMPolicy(LLMPolicyConfig(**cfg), _Ctx(backend)), backend


def test_llm_policy_decodes_each_robot_and_records_the_decision():
    policy, backend = _policy(["#### 0", "Action: 1", "move against the wind"])
    obs = _obs([5.0, 0.1, 3.0])
    enc = ScenarioEncoder(ScenarioConfig(), None).encode(obs)
    d = policy.decide(obs, enc, Retrieved([KNOWN_MEMORY[:1]] * 3, [[0.9]] * 3))
    assert d.actions.tolist() == [0, 1, 0]
    assert not d.info["fallback"].any()
    assert d.info["decoded_by"] == ["paper", "label", "phrase"]
    assert d.info["retrieved"][0] == [{"scenario": KNOWN_MEMORY[0].scenario, "action": 0, "score": 0.9}]
    assert len(d.info["prompt"][0]) == 4  # system, one experience (2 turns), the scenario
    assert backend.calls == 3  # one request per robot, all in one batch


def test_unreadable_reply_is_reasked_then_falls_back():
    # robot 0: garbage, then a good answer on the re-ask; robot 1: garbage twice → fallback
    policy, backend = _policy(["lorem", "", "#### 0", "still nothing"], max_reasks=1, fallback_action=1)
    obs = _obs([5.0, 5.0])
    d = policy.decide(obs, ScenarioEncoder(ScenarioConfig(), None).encode(obs), Retrieved.empty(2))
    assert d.actions.tolist() == [0, 1]
    assert d.info["fallback"].tolist() == [False, True]
    assert d.info["reasks"].tolist() == [1, 1]
    assert backend.calls == 4
    reask = backend.requests[2].messages
    assert reask[-2] == {"role": "assistant", "content": "lorem"} and "####" in reask[-1]["content"]


def test_no_reask_when_max_reasks_is_zero(caplog):
    policy, backend = _policy(["garbage"], max_reasks=0, fallback_action=0)
    obs = _obs([1.0])
    d = policy.decide(obs, ScenarioEncoder(ScenarioConfig(), None).encode(obs), Retrieved.empty(1))
    assert d.actions.tolist() == [0] and d.info["fallback"].tolist() == [True] and backend.calls == 1
    assert "garbage" in caplog.text  # the raw reply is logged


def test_only_allowed_actions_leave_the_policy():
    policy, _ = _policy(["#### 2", "#### 7"], max_reasks=1, fallback_action=1)
    obs = _obs([1.0, 1.0])
    d = policy.decide(obs, ScenarioEncoder(ScenarioConfig(), None).encode(obs), Retrieved.empty(2))
    assert set(d.actions.tolist()) <= {0, 1} and d.info["fallback"].all()


def test_knn_majority_weighted_and_fallback():
    e0, e1 = KNOWN_MEMORY
    policy = KNNPolicy(KNNPolicyConfig(weighted=True, fallback_action=1), None)
    retrieved = Retrieved(experiences=[[e0, e1, e1], [e0, e0, e1], [e1, e0], []],
                          scores=[[0.9, 0.2, 0.2], [0.5, 0.5, 0.9], [0.7, 0.7], []])
    d = policy.decide(_obs([1.0] * 4), Encoded(texts=["a"] * 4), retrieved)
    # robot 0: weights 0.9 (0) vs 0.4 (1) → 0; robot 1: 1.0 vs 0.9 → 0; robot 2: tie → top-1 (1);
    # robot 3: nothing retrieved → fallback 1
    assert d.actions.tolist() == [0, 0, 1, 1]
    assert d.info["fallback"].tolist() == [False, False, False, True]
    unweighted = KNNPolicy(KNNPolicyConfig(weighted=False), None).decide(
        _obs([1.0] * 4), Encoded(texts=["a"] * 4), retrieved)
    assert unweighted.actions.tolist() == [1, 0, 1, 1]


def test_llm_policy_with_threshold_script_follows_the_moth_rule(make_session):
    """End to end through the loop: an LLM that answers the moth rule in words makes the same
    decisions as the moth policy (its reply parsing, prompt and records included)."""
    base = ["episode.trials=4", "episode.start.mode=fixed",
            "episode.start.positions=[[150,-40],[120,-20],[170,30],[140,0]]"]
    moth = make_session(*base, "policy.threshold=1.0").run_trials()
    llm = make_session(*base, "policy=llm", "encoder=scenario", "llm_backend=scripted",
                       "llm_backend.mode=threshold", "llm_backend.threshold=1.0").run_trials()
    for a, b in zip(moth, llm):
        assert a.outcome == b.outcome and a.steps == b.steps
        np.testing.assert_allclose(a.trajectory, b.trajectory)
    assert all(r.counters.get("fallback") == 0 for r in llm)


def test_policy_that_needs_an_llm_is_refused_at_startup_without_one(run_cli):
    status, out, err = run_cli("policy=llm", "encoder=scenario")
    assert status == 2 and "Traceback" not in out + err
    assert "needs llm_backend to be set" in err and "scripted" in err


def test_decisions_are_recorded_and_shown(run_cli, tmp_path):
    status, out, err = run_cli("policy=llm", "encoder=scenario", "llm_backend=scripted",
                               "llm_backend.mode=threshold", "episode.trials=2", "output.plot=false")
    assert status == 0, err
    run_dir = next((tmp_path / "outputs").glob("*/*"))
    rows = [json.loads(line) for line in (run_dir / "decisions.jsonl").read_text().splitlines()]
    steps = sum(int(r["steps"]) for r in __import__("csv").DictReader(open(run_dir / "trials.csv")))
    assert len(rows) == steps  # one record per robot and step
    first = rows[0]
    assert {"trial", "step", "action", "scenario", "retrieved", "prompt", "replies", "fallback",
            "latency_s", "prompt_tokens", "completion_tokens"} <= set(first)
    status, out, err = run_cli("decision", str(run_dir), "--trial", str(first["trial"]), "--step", "0",
                               cache=False)
    assert status == 0, err
    assert "scenario:" in out and "reply 1:" in out and "[system]" in out


def _system_prompts(run_cli, tmp_path, *overrides):
    run_dir = tmp_path / "run"
    status, out, err = run_cli("policy=llm", "encoder=scenario", "llm_backend=scripted",
                               "llm_backend.mode=threshold", "episode.trials=1",
                               "episode.time_limit_s=3", "output.plot=false",
                               f"hydra.run.dir={run_dir}", *overrides)
    assert status == 0, out + err
    rows = [json.loads(line) for line in (run_dir / "decisions.jsonl").read_text().splitlines()]
    return {r["prompt"][0]["content"] for r in rows}


def test_the_paper_wind_tunnel_prompt_keeps_the_paper_wording(run_cli, tmp_path):
    expected = json.loads((DATA / "expected_prompt_2shot.json").read_text(encoding="utf-8"))
    assert _system_prompts(run_cli, tmp_path) == {expected[0]["content"]}
    assert "in a wind tunnel." in expected[0]["content"]


def test_an_arena_prompt_describes_the_arena_not_a_wind_tunnel(run_cli, tmp_path):
    (system,) = _system_prompts(run_cli, tmp_path, "+setup=arena")
    assert "wind tunnel" not in system.lower()
    assert "indoor arena" in system and "fan" in system


@pytest.mark.parametrize("override,words", [
    ("plume_source=filament", "an open area with a meandering wind"),
    ("plume_source.environment='a greenhouse'", "in a greenhouse."),
    ("policy.prompt.environment='a corridor'", "in a corridor."),  # the prompt's own wins
])
def test_the_prompt_setting_comes_from_the_setup_or_an_override(run_cli, tmp_path, override, words):
    (system,) = _system_prompts(run_cli, tmp_path, override)
    assert words in system and "wind tunnel" not in system


def test_a_system_prompt_with_an_unknown_field_is_refused():
    with pytest.raises(ValueError, match="prompt.system .*environment"):
        PromptConfig(system="You search in {place}.")
