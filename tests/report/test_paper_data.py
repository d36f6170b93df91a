"""The seed paper's numbers as the package ships them (oslkit/seed_paper/paper_tables.yaml) are
the project's shared data file, value for value; every published row has
its row config and the rows we add say why; what the report computes from them (the pace, the
time limit, the trials) comes from the file."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

from oslkit.report import load_paper

from _reportruns import PAPER, ROOT, paper_data, published

#: the shared data file (a development checkout has it beside the repository; a user does not,
#: and the package copy is what ships): OSLKIT_PAPER_TABLES points elsewhere
SHARED = Path(os.environ.get("OSLKIT_PAPER_TABLES", Path(__file__).parents[3] / "shared" /
                             "data" / "paper_tables.yaml"))


def _differences(a, b, where="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{where}.{k}: only in the {'copy' if k in a else 'shared file'}"
               for k in sorted(set(a) ^ set(b), key=str)]
        return out + [d for k in a if k in b for d in _differences(a[k], b[k], f"{where}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items in the copy, {len(b)} in the shared file"]
        return [d for i, (x, y) in enumerate(zip(a, b))
                for d in _differences(x, y, f"{where}[{i}]")]
    same = a == b and type(a) is type(b) or (isinstance(a, (int, float)) and isinstance(
        b, (int, float)) and not isinstance(a, bool) and not isinstance(b, bool) and a == b)
    return [] if same else [f"{where}: {a!r} in the copy, {b!r} in the shared file"]


@pytest.mark.skipif(not SHARED.is_file(), reason=f"the shared data file is not at {SHARED} "
                    "(a development checkout's ../shared/data; set OSLKIT_PAPER_TABLES)")
def test_the_packaged_copy_is_the_shared_data_file_value_for_value() -> None:
    shared = yaml.safe_load(SHARED.read_text(encoding="utf-8"))
    assert _differences(paper_data(), shared) == []
    assert paper_data()["tables"], "an empty file would compare equal to nothing"


def test_every_published_row_has_its_row_config_and_ours_say_why() -> None:
    paper = load_paper(PAPER)
    data = paper_data()
    assert [t.number for t in paper.tables] == [t["id"] for t in data["tables"]]
    for t in paper.tables:
        assert [p.label for p in t.published] == [label for label, _ in published(data, t.number)]
        for p in t.published:
            config = paper.config_of(p)
            assert (config.table, config.label, config.ours) == (t.number, p.label, None)
    ours = {r.id: r.ours for r in paper.rows.values() if r.ours}
    assert set(ours) == {"t2_flipped_0shot", "t2_flipped_3shot", "t2_flipped_5shot",
                         "t6_hint_only_0shot", "t6_moth", "t6_dqn"}
    assert all(len(why.split()) >= 5 for why in ours.values())
    # the trials each side had: Tables 2-5 as sr: [k, 10]; Table 6 as a fraction of the five
    # runs its 'about' names
    assert {p.trials for t in paper.tables[:4] for p in t.published} == {10}
    six = next(t for t in data["tables"] if t["id"] == 6)
    assert "five runs per setting" in six["about"]
    assert [(p.successes, p.trials) for p in paper.table(6).published] == [
        (round(r["sr_fraction"] * 5), 5) for r in six["rows"]]


def test_the_pace_of_the_simulation_rows_is_the_papers() -> None:
    """conf/row/pace/paper.yaml (what Tables 2-5's rows run with): the base speed is Table
    3's fixed-speed row's TD / ST, the time limit the search time of Table 5's rows that failed
    every trial, and a step v · dt stays under the success radius."""
    pace = yaml.safe_load((ROOT / "conf" / "row" / "pace" / "paper.yaml").read_text())
    hint_only = dict(published(paper_data(), 3))["Hint Only"]
    assert pace["motion"]["speed_mps"] == round(hint_only["td_m"] / hint_only["st_s"], 2)
    limit, how = load_paper(PAPER).time_limit(4)
    assert pace["episode"]["time_limit_s"] == limit == 99
    assert {r["st_s"] for _, r in published(paper_data(), 5) if r["sr"][0] == 0} == {99}
    assert pace["motion"]["speed_mps"] * pace["dt_s"] < 0.10  # the success radius (m)
    assert pace["plume_source"]["frame_dt_s"] == pace["dt_s"]
    assert pace["plume_source"]["n_frames"] * pace["dt_s"] == 100  # the ordinary 100 s cycle
