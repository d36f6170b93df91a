"""Fixtures of the PIV tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def piv_cache(tmp_path_factory) -> Path:
    """A cache_dir for processed frames, shared by the session's tests."""
    return tmp_path_factory.mktemp("piv-cache")
