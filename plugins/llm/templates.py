"""Checking the ``str.format`` templates that live in config (scenario, prompt, reasoning)."""

from __future__ import annotations

from typing import Any, Mapping

__all__ = ["check_template"]


def check_template(key: str, template: str, fields: Mapping[str, Any]) -> None:
    """Raise ValueError (naming ``key`` and the allowed fields) unless ``template`` formats
    with example ``fields``; called from config ``__post_init__`` so mistakes show at startup."""
    try:
        template.format_map(dict(fields))
    except (KeyError, IndexError, ValueError, AttributeError) as exc:
        raise ValueError(f"{key} is not a valid format string with the fields "
                         f"{sorted(fields)}: {exc!r}") from None
