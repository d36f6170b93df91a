"""The knowledge-driven LLM policy: scenario encoder, prompts, decoder, LLM backends."""

from __future__ import annotations

from oslkit import hookimpl

from .encoder import ScenarioEncoder


@hookimpl
def register_encoders(register):
    register("scenario", ScenarioEncoder)
