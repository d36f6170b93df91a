"""One seed, one independent random stream per slot."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from oslkit.seeding import rng_for


def test_equal_seed_and_slot_give_equal_streams():
    assert np.array_equal(rng_for(7, "policy").random(20), rng_for(7, "policy").random(20))


def test_other_slot_or_seed_gives_another_stream():
    base = rng_for(7, "policy").random(20)
    assert not np.array_equal(base, rng_for(7, "sensors.chemical").random(20))
    assert not np.array_equal(base, rng_for(8, "policy").random(20))
    assert not np.array_equal(rng_for(0, "episode.start").random(5),
                              rng_for(0, "sensors.anemometer").random(5))


def test_streams_are_stable_across_processes():
    """Derived from the slot's bytes, not Python's per-process salted hash()."""
    code = ("from oslkit.seeding import rng_for; "
            "print(*rng_for(3, 'sensors.chemical').integers(0, 2**31, 4))")
    env = {**os.environ, "PYTHONHASHSEED": "123"}  # another str hash() salt than ours
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env)
    here = rng_for(3, "sensors.chemical").integers(0, 2**31, 4)
    assert [int(v) for v in out.stdout.split()] == here.tolist()
