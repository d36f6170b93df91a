"""The prompt generator (paper Sec. 3.2, Figs. A.21 and A.22).

A prompt is a chat:

1. a fixed **system** message: the task in its setting (``{environment}``: the plume source's
   description of the setup, "a wind tunnel" in the paper's experiments, or
   ``policy.prompt.environment``), the two actions with their heading rule, and the required
   output format;
2. the **few-shot experiences** retrieved from memory, each as a user turn (its scenario) and
   an assistant turn (its reasoning, ending in the answer);
3. the **current scenario** as the last user turn, asking for brief step-by-step reasoning
   before the answer.

All texts live in config (:class:`PromptConfig`), so a prompt ablation is an override.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

from oslkit.types import Experience

from .templates import check_template

__all__ = ["PAPER_ENVIRONMENT", "PromptConfig", "build_messages", "answer_line", "system_message"]

#: the setting the paper's prompts name (Fig. A.21)
PAPER_ENVIRONMENT = "a wind tunnel"

SYSTEM_PROMPT = (
    "You are the navigation module of a mobile robot that must find the source of an odor plume "
    "in {environment}. At every step you read the robot's position, the odor concentration and "
    "the wind, and you choose one action:\n"
    "0: move against the wind direction (surge upwind, heading = wind direction + 180 degrees);\n"
    "1: move across the wind direction (cast crosswind, heading = wind direction + 90 degrees).\n"
    "Reason briefly, step by step, then end your reply with the line "
    "'Response to user:#### <action>', where <action> is 0 or 1.")
QUESTION = "{scenario}\nWhich action should the robot take? Think step by step briefly, then answer."
ANSWER = "Response to user:#### {action}"


@dataclass
class PromptConfig:
    #: the fixed system message (field: ``environment``, the setup in words)
    system: str = SYSTEM_PROMPT
    #: the setup in words for ``{environment}``; None: the plume source's description
    #: ("a wind tunnel" for the paper's wind tunnel, the arena for +setup=arena, …)
    environment: Optional[str] = None
    #: the user turn around a scenario description (field: ``scenario``)
    question: str = QUESTION
    #: how an experience's answer is written after its reasoning (field: ``action``)
    answer: str = ANSWER

    def __post_init__(self) -> None:
        check_template("prompt.system", self.system, {"environment": ""})
        check_template("prompt.question", self.question, {"scenario": ""})
        check_template("prompt.answer", self.answer, {"action": 0})


def answer_line(action: int, prompt: PromptConfig) -> str:
    return prompt.answer.format_map({"action": int(action)})


def system_message(prompt: PromptConfig, environment: str = PAPER_ENVIRONMENT) -> str:
    """The system message in ``environment`` (``prompt.environment`` wins when set)."""
    return prompt.system.format_map({"environment": prompt.environment or environment})


def build_messages(scenario: str, experiences: Sequence[Experience], prompt: PromptConfig,
                   environment: str = PAPER_ENVIRONMENT) -> list[dict[str, str]]:
    """The chat for one robot: system (set in ``environment``), then each experience as a
    user/assistant pair, then the current scenario."""
    messages = [{"role": "system", "content": system_message(prompt, environment)}]
    for exp in experiences:
        reply = exp.reasoning.strip()
        if "####" not in reply:  # experiences store reasoning; the answer line is the format's
            reply = f"{reply}\n{answer_line(exp.action, prompt)}".strip()
        messages.append({"role": "user", "content": prompt.question.format_map({"scenario": exp.scenario})})
        messages.append({"role": "assistant", "content": reply})
    messages.append({"role": "user", "content": prompt.question.format_map({"scenario": scenario})})
    return messages
