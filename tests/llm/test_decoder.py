"""The action decoder: every documented form, and fuzzing on random text."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oslkit_plugins.llm.decoder import decode_action


@pytest.mark.parametrize("reply, action, method", [
    ("Response to user:#### 0", 0, "paper"),
    ("Concentration is high so I surge.\nResponse to user:#### 1", 1, "paper"),
    ("first #### 1, on reflection #### 0", 0, "paper"),  # the last answer counts
    ('{"action": 1, "reason": "lost the plume"}', 1, "json"),
    ('Reasoning... {"action": "0"}', 0, "json"),
    ("Action: 1", 1, "label"),
    ("answer = 0", 0, "label"),
    ("Decision: (1)", 1, "label"),
    ("Action: **0**", 0, "label"),
    ("The robot should take the action of 1.", 1, "label"),
    ("1", 1, "bare"),
    ("  0. ", 0, "bare"),
    ("I will move against the wind direction.", 0, "phrase"),
    ("Best to cast crosswind now.", 1, "phrase"),
])
def test_documented_forms(reply, action, method):
    result = decode_action(reply)
    assert (result.action, result.method) == (action, method)


@pytest.mark.parametrize("reply", ["", "   ", "lorem ipsum dolor", "#### 2", "Action: 7",
                                   '{"action": 5}', "surge or cast, hard to say", "-1"])
def test_unreadable_or_disallowed_replies_give_none(reply):
    assert decode_action(reply).action is None


def test_allowed_set_is_respected():
    assert decode_action("#### 2", allowed=(0, 1, 2)).action == 2
    assert decode_action("#### 2", allowed=(0, 1)).action is None


def test_json_is_parsed_not_evaluated():
    # a Python expression in place of a value must not be evaluated
    assert decode_action('{"action": __import__("os").getpid()}').action is None


@settings(max_examples=400, deadline=None)
@given(st.text())
def test_fuzz_any_text_decodes_to_an_allowed_action_or_none(text):
    result = decode_action(text)
    assert result.action in (None, 0, 1)
    assert isinstance(result.method, str) and result.method


@settings(max_examples=200, deadline=None)
@given(st.text(), st.sampled_from([0, 1]), st.text(alphabet=st.characters(blacklist_characters="#{}"), max_size=40))
def test_fuzz_paper_answer_after_any_reasoning_is_read(prefix, action, suffix_noise):
    # reasoning free of '####' followed by the paper's answer line decodes to that answer
    prefix = prefix.replace("#", "")
    assert decode_action(f"{prefix}\nResponse to user:#### {action}").action == action


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([0, 1]), st.dictionaries(st.text(max_size=8).filter(lambda k: k != "action"),
                                                st.integers(), max_size=3))
def test_fuzz_json_answers(action, extra):
    assert decode_action(json.dumps({**extra, "action": action})).action == action
