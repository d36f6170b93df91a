"""``oslkit_plugins.llm.backends`` stays the one place to import the LLM backends' names from."""

from __future__ import annotations

import oslkit_plugins.llm.backends as backends
from oslkit_plugins.llm import calls, failures, litellm_backend, local


def test_the_facade_hands_on_the_same_objects_as_their_modules():
    homes = (calls, failures, litellm_backend, local)
    for name in backends.__all__:
        home = [m for m in homes if name in getattr(m, "__all__", ())]
        assert len(home) == 1, f"{name} should have one home module, has {home}"
        assert getattr(backends, name) is getattr(home[0], name)
