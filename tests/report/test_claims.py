"""The verdict rule of the paper's claims (oslkit.report.claims), on constructed rows: one claim
our runs support, one they contradict, one they cannot test (an LLM row run with the bundled
model, a row not run), one too few trials decide; the difference interval against Newcombe's
own example; which LLM runs can speak for the paper, from provenance.json; and the checklist the
report opens with, from real rows."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from oslkit.metrics import wilson_interval
from oslkit.report import build_report, load_paper
from oslkit.report.claims import (CONTRADICTED, INCONCLUSIVE, SUPPORTED, UNTESTABLE, Check,
                                  Claim, Evidence, difference_interval, judge, judge_check,
                                  llm_evidence)
from oslkit.report.collect import Job

from _reportruns import PAPER, md_tables

BUNDLED = ("run with the bundled SmolLM2-135M (smollm2, from its provenance.json): a "
           "135M-parameter model whose answers are close to chance cannot speak for the "
           "paper's large hosted LLM")


def _rows(**counts) -> dict[str, Evidence]:
    return {row: Evidence(row, row, *value) for row, value in counts.items()}


def _claim(*checks: Check) -> Claim:
    return Claim("c", "a claim", (4,), tuple(checks))


def test_a_claim_our_runs_support() -> None:
    paper = load_paper(PAPER)
    claim = _claim(Check("beats", ("t4_llm", "t4_moth")), Check("matches", ("t4_moth",)))
    # the paper's moth: 7/10 = 0.70, inside [0.60, 0.78] of our 70/100
    result = judge(claim, _rows(t4_llm=(98, 100), t4_moth=(70, 100)), paper)
    assert result.verdict == SUPPORTED
    beats, matches = result.checks
    d, lo, hi = difference_interval(98, 100, 70, 100)
    assert lo > 0 and beats.numbers == (f"ours 98/100 against 70/100, difference {d:+.2f} "
                                        f"[{lo:+.2f}, {hi:+.2f}]")
    low, high = wilson_interval(70, 100)
    assert matches.numbers == f"ours 70/100 [{low:.2f}, {high:.2f}] holds it"
    assert matches.statement == "t4_moth at the paper's 0.70"
    assert matches.paper_verdict == "7/10 [0.40, 0.89]"  # the paper's own interval, for a reader
    # the same rule on the paper's own 10 trials (10/10 against 7/10) cannot tell
    assert beats.paper_verdict.startswith(f"{INCONCLUSIVE} (10/10 against 7/10, difference +0.30")


def test_a_claim_our_runs_contradict() -> None:
    paper = load_paper(PAPER)
    claim = _claim(Check("beats", ("t4_llm", "t4_moth")), Check("matches", ("t4_moth",)),
                   Check("more_than", ("t5_llm",), 0.5))
    result = judge(claim, _rows(t4_llm=(5, 100), t4_moth=(30, 100), t5_llm=(8, 40)), paper)
    assert result.verdict == CONTRADICTED
    assert [c.verdict for c in result.checks] == [CONTRADICTED] * 3
    assert result.checks[1].numbers.endswith("] excludes it")  # 0.70 is not in [0.22, 0.40]
    # one supported check does not save it
    mixed = judge(claim, _rows(t4_llm=(99, 100), t4_moth=(30, 100), t5_llm=(30, 40)), paper)
    assert [c.verdict for c in mixed.checks] == [SUPPORTED, CONTRADICTED, SUPPORTED]
    assert mixed.verdict == CONTRADICTED


def test_a_claim_that_is_not_testable_here() -> None:
    """An LLM row run with the bundled model (read from its provenance.json), and a row not
    run: not testable, whatever the numbers say, and the report says why."""
    paper = load_paper(PAPER)
    job = Job("t4", Path("."), "complete", config={"llm_backend": {"name": "smollm2"}},
              provenance={"llm": {"backend": "smollm2", "model": "SmolLM2-135M-Instruct"}})
    ok, why = llm_evidence(job)
    assert not ok and why == BUNDLED
    rows = {"t4_llm": Evidence("t4_llm", "LLM (Table 4)", 1, 100, False, why),
            "t4_moth": Evidence("t4_moth", "moth (Table 4)", 99, 100)}
    claim = _claim(Check("beats", ("t4_llm", "t4_moth")), Check("matches", ("t4_dqn_1000",)))
    result = judge(claim, rows, paper)
    assert result.verdict == UNTESTABLE  # though our numbers contradict it
    assert [c.verdict for c in result.checks] == [UNTESTABLE, UNTESTABLE]
    assert result.reasons == [f"{BUNDLED}: LLM (Table 4)", "not run: t4_dqn_1000"]


def test_too_few_trials_are_inconclusive() -> None:
    result = judge(_claim(Check("beats", ("a", "b")), Check("more_than", ("a",), 0.5)),
                   _rows(a=(10, 10), b=(8, 10)))
    assert [c.verdict for c in result.checks] == [INCONCLUSIVE, SUPPORTED]
    assert result.verdict == INCONCLUSIVE


def test_the_verdict_order() -> None:
    """Not testable beats contradicted beats inconclusive beats supported."""
    paper = load_paper(PAPER)
    contradicted = Check("matches", ("t4_moth",))
    assert judge(_claim(contradicted), _rows(t4_moth=(0, 100)), paper).verdict == CONTRADICTED
    for counts, verdict in (({"t4_moth": (0, 100), "a": (5, 10), "b": (5, 10)}, CONTRADICTED),
                            ({"t4_moth": (0, 100), "a": (5, 10)}, UNTESTABLE)):
        assert judge(_claim(contradicted, Check("beats", ("a", "b"))), _rows(**counts),
                     paper).verdict == verdict


def test_the_difference_interval_is_newcombes() -> None:
    """Newcombe (1998), Statistics in Medicine 17:873, Table II, example (a): 56/70 − 48/80
    = 0.2000, 95 % interval 0.0524 to 0.3339 by method 10."""
    d, lo, hi = difference_interval(56, 70, 48, 80)
    assert (round(d, 4), round(lo, 4), round(hi, 4)) == (0.2, 0.0524, 0.3339)


@pytest.mark.parametrize("provenance, config, testable, says", [
    ({"llm": {"backend": "litellm", "model": "openai/gpt-4o"}}, {}, True,
     "run with litellm: openai/gpt-4o"),
    ({"llm": {"backend": "litellm", "model": "openai/smollm2-135m"}}, {}, False, "SmolLM2-135M"),
    ({"llm": {"backend": "scripted"}}, {}, False, "scripted test backend"),
    (None, {"llm_backend": {"name": "smollm2_server"}}, False, "from its config.yaml"),
])
def test_which_llm_runs_can_speak_for_the_paper(provenance, config, testable, says) -> None:
    ok, why = llm_evidence(Job("j", Path("."), "complete", config=config, provenance=provenance))
    assert ok is testable and says in why


def test_a_check_of_an_unknown_row_is_an_error(tmp_path: Path) -> None:
    from oslkit.report import ReportError

    from _reportruns import copy_paper

    paper = copy_paper(tmp_path / "paper")
    manifest = paper / "reproduction.yaml"
    manifest.write_text(manifest.read_text().replace("beats: [t4_llm, t4_moth]",
                                                     "beats: [t4_llm, t4_mouth]"))
    with pytest.raises(ReportError, match="claim llm_beats_baselines: no row config 't4_mouth'"):
        load_paper(paper, cache=False)


def test_the_report_opens_with_the_claims_checked_on_its_rows(sweep: Path) -> None:
    """The real rows: the moth claim's verdict is the rule's on the two moth jobs, the flipped
    map's claim is not testable (the LLM row ran the scripted backend, DQN was not run)."""
    import csv

    text = build_report(sweep, maps=False).md.read_text(encoding="utf-8")
    assert re.match(r"# [^\n]*\n\n## The paper's claims\n", text)
    claims = {r["claim"]: r for r in md_tables(text)["The paper's claims"]}
    paper = load_paper(PAPER)
    assert len(claims) == len(paper.claims)
    counts = {}
    for job, row in (("0", "t4_moth"), ("1", "t5_moth")):
        s = next(csv.DictReader(open(sweep / job / "summary.csv", encoding="utf-8")))
        counts[row] = (int(s["successes"]), int(s["trials"]))
    moth = next(c for c in paper.claims if c.id == "moth_both_maps")
    expected = judge(moth, _rows(**counts), paper)
    assert claims[moth.claim]["verdict"].endswith(expected.verdict)
    assert expected.verdict in (SUPPORTED, CONTRADICTED)
    flipped = claims[next(c.claim for c in paper.claims if c.id == "dqn_fails_flipped")]
    assert flipped["verdict"].endswith(UNTESTABLE)
    assert "scripted test backend" in flipped["why not testable; caveats"]
    assert "not run: DQN, 1000 training episodes (Table 5)" in flipped["why not testable; caveats"]
    arena = claims[next(c.claim for c in paper.claims if c.id == "arena_memory_helps")]
    assert "speaks for the twin" in arena["why not testable; caveats"]
