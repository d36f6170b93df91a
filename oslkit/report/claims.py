"""The paper's claims, checked on our runs: each a list of checks on rows, each check's verdict
from the rows' successes and trials, and the claim's verdict from its checks.

A check is one of

* ``beats: [A, B]`` — A's success rate is higher than B's: the 95 % interval of the difference
  p_A − p_B (Newcombe's hybrid score interval, built from the two rows' Wilson intervals) lies
  above 0: **supported**; below 0 (B is the better one): **contradicted**; it holds 0:
  **inconclusive** (too few trials to tell);
* ``matches: A`` — the paper's success rate for A lies inside our 95 % Wilson interval:
  **supported**; outside: **contradicted**;
* ``more_than: [A, x]`` — A's success rate is above x: our interval above x: **supported**;
  below x: **contradicted**; holding x: **inconclusive**.

A check is **not testable here** where one of its rows has no results, or is an LLM row whose
runs cannot speak for the paper's LLM (:func:`llm_evidence`: the bundled 135M model, the
scripted test backend), read from the job's ``provenance.json`` (else its config). A claim is
*not testable here* if any of its checks is, else *contradicted* if any check is, else
*supported* if every check is, else *inconclusive*. The same rule applied to the paper's own
trials (``paper_verdict``) says what the paper's 10 trials could show by themselves; for a
``matches`` check it gives the paper's own interval instead, which the rule does not use (a
published 0/10 is compared as 0.00, though 10 trials cannot tell 0 from 0.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from ..metrics import wilson_interval
from .collect import Job, ReportError

__all__ = ["CONTRADICTED", "Check", "CheckResult", "Claim", "ClaimResult", "Evidence",
           "INCONCLUSIVE", "SUPPORTED", "UNTESTABLE", "VERDICTS", "difference_interval",
           "judge", "judge_check", "llm_evidence", "parse_claims"]

SUPPORTED = "supported"
CONTRADICTED = "contradicted"
INCONCLUSIVE = "inconclusive"
UNTESTABLE = "not testable here"
VERDICTS = (SUPPORTED, CONTRADICTED, INCONCLUSIVE, UNTESTABLE)
MARK = {SUPPORTED: "✓", CONTRADICTED: "✗", INCONCLUSIVE: "?", UNTESTABLE: "–"}

_KINDS = ("beats", "matches", "more_than")
NOT_RUN = "not run"


@dataclass(frozen=True)
class Check:
    kind: str
    rows: tuple[str, ...]
    value: float | None = None


@dataclass(frozen=True)
class Claim:
    id: str
    claim: str
    tables: tuple[int, ...]
    checks: tuple[Check, ...]


def parse_claims(items: Sequence[Any], paper: Any, where: str) -> list[Claim]:
    """The manifest's ``claims``, checked: known kinds, known rows, a published row for
    ``matches``."""
    out = []
    for i, item in enumerate(items, 1):
        at = f"{where}: claim {i}"
        if not isinstance(item, dict) or not item.get("id") or not item.get("claim"):
            raise ReportError(f"{at}: a claim needs an 'id', a 'claim' and 'checks'")
        at = f"{where}: claim {item['id']}"
        checks = []
        for c in item.get("checks") or []:
            if not isinstance(c, dict) or len(c) != 1 or next(iter(c)) not in _KINDS:
                raise ReportError(f"{at}: a check is one of {', '.join(_KINDS)}; got {c!r}")
            kind, args = next(iter(c.items()))
            if kind == "beats":
                if not isinstance(args, list) or len(args) != 2:
                    raise ReportError(f"{at}: beats takes [A, B]; got {args!r}")
                check = Check(kind, (str(args[0]), str(args[1])))
            elif kind == "matches":
                check = Check(kind, (str(args),))
            else:
                if (not isinstance(args, list) or len(args) != 2
                        or not isinstance(args[1], (int, float)) or not 0 <= args[1] <= 1):
                    raise ReportError(f"{at}: more_than takes [A, a rate in [0, 1]]; got {args!r}")
                check = Check(kind, (str(args[0]),), float(args[1]))
            for row in check.rows:
                if row not in paper.rows:
                    raise ReportError(f"{at}: no row config {row!r}")
            if kind == "matches" and paper.published(check.rows[0]) is None:
                raise ReportError(f"{at}: matches {check.rows[0]}, a row the paper did not "
                                  "publish")
            checks.append(check)
        if not checks:
            raise ReportError(f"{at}: it has no checks")
        out.append(Claim(str(item["id"]), str(item["claim"]),
                         tuple(int(t) for t in item.get("tables") or ()), tuple(checks)))
    return out


# ----------------------------------------------------------------------------- evidence
@dataclass(frozen=True)
class Evidence:
    """What one row gives a check: its successes of trials, and whether it can speak for the
    paper (``why`` says why not, or what ran it)."""

    row: str
    label: str
    successes: int | None = None
    trials: int | None = None
    testable: bool = True
    why: str = ""

    @property
    def has_results(self) -> bool:
        return self.trials is not None and self.trials > 0

    @property
    def rate(self) -> float:
        return self.successes / self.trials if self.has_results else math.nan

    def text(self) -> str:
        if not self.has_results:
            return f"{self.label}: not run"
        lo, hi = wilson_interval(self.successes, self.trials)
        return f"{self.label}: {self.successes}/{self.trials} [{lo:.2f}, {hi:.2f}]"


BUNDLED = ("smollm2", "smollm2_server")


def llm_evidence(job: Job) -> tuple[bool, str]:
    """Whether an LLM job's runs can speak for the paper's LLM (a large hosted model), and
    why, from its provenance.json (the backend and model it ran), else its config."""
    record = job.provenance.get("llm") if isinstance(job.provenance, dict) else None
    if isinstance(record, dict):
        backend = record.get("backend")
        model = record.get("model_id") or record.get("model")
        source = "provenance.json"
    else:
        backend = job.value("llm_backend.name")
        model = job.value("llm_backend.model")
        source = "config.yaml"
    if backend in BUNDLED or "smollm" in str(model or "").lower():
        return False, (f"run with the bundled SmolLM2-135M ({backend}, from its {source}): a "
                       "135M-parameter model whose answers are close to chance cannot speak for "
                       "the paper's large hosted LLM")
    if backend == "scripted":
        return False, (f"run with the scripted test backend (from its {source}): a fixed rule, "
                       "not a language model")
    if not backend or backend == "none":
        return False, "no LLM is recorded for it"
    return True, f"run with {backend}" + (f": {model}" if model else "")


# ----------------------------------------------------------------------------- verdicts
def difference_interval(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """p1 − p2 and its 95 % interval (Newcombe 1998, method 10: from the Wilson intervals)."""
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson_interval(k1, n1)
    l2, u2 = wilson_interval(k2, n2)
    d = p1 - p2
    return (d, d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
            d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2))


@dataclass(frozen=True)
class CheckResult:
    check: Check
    verdict: str
    #: what is checked, in words ("3-shot (Table 2) beats 0-shot (Table 2)")
    statement: str
    #: the numbers the verdict comes from ("" where it has none)
    numbers: str = ""
    #: why the check is not testable here: (the rows, the reason) pairs
    why: tuple[tuple[tuple[str, ...], str], ...] = ()
    #: the same rule on the paper's own trials (for ``matches``: the paper's successes and
    #: their Wilson interval, which the rule leaves aside); "" where it has no trials
    paper_verdict: str = ""

    @property
    def text(self) -> str:
        text = self.statement + (f": {self.numbers}" if self.numbers else "")
        return text + (" — " + "; ".join(f"{reason}: {'; '.join(who)}" if who else reason
                                         for who, reason in self.why) if self.why else "")


def _counts(e: Evidence) -> str:
    return f"{e.successes}/{e.trials}"


def _rule(check: Check, counts: Sequence[tuple[int, int]], paper_sr: float | None
          ) -> tuple[str, str]:
    """(verdict, the numbers it came from) of a check on (successes, trials) per row."""
    if check.kind == "beats":
        (k1, n1), (k2, n2) = counts
        d, lo, hi = difference_interval(k1, n1, k2, n2)
        verdict = SUPPORTED if lo > 0 else CONTRADICTED if hi < 0 else INCONCLUSIVE
        return verdict, (f"{k1}/{n1} against {k2}/{n2}, difference {d:+.2f} "
                         f"[{lo:+.2f}, {hi:+.2f}]")
    (k, n), = counts
    lo, hi = wilson_interval(k, n)
    if check.kind == "matches":
        inside = lo - 1e-12 <= paper_sr <= hi + 1e-12
        return (SUPPORTED if inside else CONTRADICTED,
                f"{k}/{n} [{lo:.2f}, {hi:.2f}] {'holds' if inside else 'excludes'} it")
    x = check.value
    verdict = SUPPORTED if lo > x else CONTRADICTED if hi < x else INCONCLUSIVE
    return verdict, f"{k}/{n} [{lo:.2f}, {hi:.2f}]"


def _statement(check: Check, rows: Sequence[Evidence], paper_sr: float | None) -> str:
    if check.kind == "beats":
        return f"{rows[0].label} beats {rows[1].label}"
    if check.kind == "matches":
        return (f"{rows[0].label} at the paper's {paper_sr:.2f}"
                if paper_sr is not None else f"{rows[0].label} as in the paper")
    return f"{rows[0].label} above {check.value:g}"


def judge_check(check: Check, evidence: Mapping[str, Evidence], paper: Any = None
                ) -> CheckResult:
    """One check's verdict on our rows (``evidence`` by row id), and on the paper's own."""
    rows = [evidence.get(r) or Evidence(r, r) for r in check.rows]
    published = [paper.published(r) if paper is not None else None for r in check.rows]
    paper_sr = published[0].sr if published[0] is not None else None
    statement = _statement(check, rows, paper_sr)
    paper_counts = [(p.successes, p.trials) for p in published
                    if p is not None and p.trials]
    paper_verdict = ""
    if check.kind != "matches" and len(paper_counts) == len(check.rows):
        verdict, numbers = _rule(check, paper_counts, paper_sr)
        paper_verdict = f"{verdict} ({numbers})"
    if check.kind == "matches" and published[0] is not None and published[0].trials:
        p = published[0]
        lo, hi = wilson_interval(p.successes, p.trials)
        paper_verdict = f"{p.successes}/{p.trials} [{lo:.2f}, {hi:.2f}]"
    missing = [e.label for e in rows if not e.has_results]
    why = ((tuple(missing), NOT_RUN),) if missing else ()
    why += tuple(((e.label,), e.why) for e in rows if e.has_results and not e.testable)
    if check.kind == "matches" and paper_sr is None:
        why += (((), "the paper gives no success rate"),)
    if why:
        numbers = ", ".join(f"{_counts(e)}" for e in rows if e.has_results)
        return CheckResult(check, UNTESTABLE, statement, numbers and f"ours {numbers}", why,
                           paper_verdict)
    verdict, numbers = _rule(check, [(e.successes, e.trials) for e in rows], paper_sr)
    return CheckResult(check, verdict, statement, f"ours {numbers}", (), paper_verdict)


@dataclass(frozen=True)
class ClaimResult:
    claim: Claim
    verdict: str
    checks: tuple[CheckResult, ...]
    #: said of the claim as a whole (a table that compares a simulated twin with a real robot)
    caveats: tuple[str, ...] = field(default_factory=tuple)

    @property
    def reasons(self) -> list[str]:
        """Why the claim is not testable here: each reason once, with the rows it holds for."""
        by_reason: dict[str, list[str]] = {}
        for c in self.checks:
            for who, reason in c.why:
                rows = by_reason.setdefault(reason, [])
                rows += [w for w in who if w not in rows]
        return [f"{reason}: {'; '.join(rows)}" if rows else reason
                for reason, rows in by_reason.items()]


def judge(claim: Claim, evidence: Mapping[str, Evidence], paper: Any = None,
          caveats: Sequence[str] = ()) -> ClaimResult:
    """A claim's verdict from its checks (the rule in this module's docstring)."""
    results = tuple(judge_check(c, evidence, paper) for c in claim.checks)
    verdicts = {r.verdict for r in results}
    if UNTESTABLE in verdicts:
        verdict = UNTESTABLE
    elif CONTRADICTED in verdicts:
        verdict = CONTRADICTED
    elif verdicts == {SUPPORTED}:
        verdict = SUPPORTED
    else:
        verdict = INCONCLUSIVE
    return ClaimResult(claim, verdict, results, tuple(caveats))
