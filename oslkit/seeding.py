"""One seed, one independent generator per component.

Each component's generator is derived from the run seed and its config slot name
(``"policy"``, ``"sensors.chemical"``, ``"episode.start"``) through NumPy's SeedSequence, so
adding or removing a component never changes the random streams of the others, and the same
config gives the same results on every run.
"""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["rng_for"]


def rng_for(seed: int, slot: str) -> np.random.Generator:
    """The generator of ``slot`` for run seed ``seed`` (stable across processes and versions)."""
    key = zlib.crc32(slot.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(key,)))
