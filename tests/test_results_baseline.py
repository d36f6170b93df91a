"""Fixed-seed commands give the same trials as the stored baseline (tests/results_baseline.py).

A failure here means a change altered results. If it meant to, rewrite the baseline with
``python tests/results_baseline.py --write`` and say how and why in the commit; if it did not,
it is a bug.
"""

from __future__ import annotations

import json

import pytest

from results_baseline import CASES, DATA, MACHINE_DEPENDENT, PIV, cpu_signature, run_case, steps_digest

DIGESTS = json.loads((DATA / "steps.sha256.json").read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_same_command_gives_the_same_trials(name, tmp_path, cli_environ):
    if name == "jet_moth" and not (PIV / "pivmat_jet").exists():
        pytest.skip(f"the PIV test data is not at {PIV} (set OSLKIT_PIV_DATA)")
    if name in MACHINE_DEPENDENT and DIGESTS.get("cpu_signature") != cpu_signature():
        pytest.skip(f"{name}'s baseline was written on a CPU with other instruction-set flags, "
                    f"where torch may round differently")
    # a cache of its own: the shared test cache holds checkpoints and memories other tests made
    # with other settings under the same names
    run_dir = run_case(name, tmp_path / name, tmp_path / "cache", env=cli_environ)
    expected = (DATA / f"{name}.trials.csv").read_text(encoding="utf-8").splitlines()
    got = (run_dir / "trials.csv").read_text(encoding="utf-8").splitlines()
    assert got[0] == expected[0], "the columns of trials.csv changed"
    for want, have in zip(expected[1:], got[1:]):
        assert have == want, f"{name}: trial {want.split(',')[0]} changed"
    assert len(got) == len(expected)
    assert steps_digest(run_dir) == DIGESTS[name], f"{name}: steps.csv changed"
