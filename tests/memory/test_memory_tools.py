"""``python -m oslkit memory …`` and the JSON Lines export: a lossless round trip, the commands'
output, and bad input reported without a traceback."""

from __future__ import annotations

import json

import numpy as np
import pytest

from oslkit_plugins.memory import (MemoryStoreError, StoreConfig, export_jsonl, import_records,
                                   make_embedder, open_store, read_jsonl)
from oslkit_plugins.memory.cli import main as memory_main

from _memdata import make_experiences, scenario


def _points(store):
    return sorted(((pid, exp, vec.tolist()) for pid, exp, vec in store.points(with_vectors=True)),
                  key=lambda p: str(p[0]))


@pytest.fixture
def memory_folder(tmp_path):
    folder = tmp_path / "mem"
    config = StoreConfig(path=str(folder), embedder="hashing", embedder_options={"dim": 48})
    with open_store(config) as store:
        exps = make_experiences(6)
        exps.append(exps[0].__class__("Ünïcode scenario — 6.8 °", "why: ✓", 1,
                                      {"nested": {"list": [1, 2.5, None, "x"]}, "flag": True}))
        store.add(exps)
    return folder


def test_export_import_round_trip_is_lossless(tmp_path, memory_folder):
    out1, out2 = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    src = StoreConfig(path=str(memory_folder), embedder="hashing", embedder_options={"dim": 48})
    with open_store(src, create_if_missing=False) as store:
        assert export_jsonl(store, out1) == 7
        before = _points(store)
    header, records = read_jsonl(out1)
    assert header["embedder"] == "hashing" and header["dim"] == 48 and header["count"] == 7
    dst = StoreConfig(path=str(tmp_path / "copy"), embedder="hashing", embedder_options={"dim": 48})
    with open_store(dst) as store:
        assert import_records(store, header, records) == 7
        after = _points(store)
        export_jsonl(store, out2)
    assert [(p, e) for p, e, _ in after] == [(p, e) for p, e, _ in before]  # ids and payloads
    np.testing.assert_array_equal([v for *_, v in after], [v for *_, v in before])
    assert out1.read_text(encoding="utf-8") == out2.read_text(encoding="utf-8")


@pytest.mark.slow  # the same commands in process: the tests below
def test_command_line_round_trip_info_list_and_search(tmp_path, memory_folder, run_cli):
    out = tmp_path / "out.jsonl"
    status, stdout, err = run_cli("memory", "export", str(memory_folder), str(out), cache=False)
    assert status == 0, err
    assert "exported 7 experiences" in stdout
    status, stdout, err = run_cli("memory", "import", str(out), str(tmp_path / "copy"), cache=False)
    assert status == 0, err
    assert "imported 7 experiences" in stdout
    status, stdout, err = run_cli("memory", "info", str(tmp_path / "copy"), cache=False)
    assert status == 0, err
    assert "experiences: 7" in stdout and "dimension:   48" in stdout and "hashing" in stdout
    status, stdout, err = run_cli("memory", "list", str(tmp_path / "copy"), "--limit", "2",
                                  cache=False)
    assert status == 0, err
    assert stdout.startswith("7 experiences") and "… 5 more" in stdout
    query = "concentration 6.80 at position (60, 11)"
    status, stdout, err = run_cli("memory", "search", str(tmp_path / "copy"), query, "-k", "3",
                                  cache=False)
    assert status == 0, err
    ranks = [ln for ln in stdout.splitlines() if ln[:3].strip().isdigit()]
    assert len(ranks) == 3
    # the order the library gives for the same query
    config = StoreConfig(path=str(tmp_path / "copy"), embedder="hashing", embedder_options={"dim": 48})
    with open_store(config, create_if_missing=False) as store:
        hits = store.search_texts([query], 3)[0]
    assert [f"{h.score:.4f}" for h in hits] == [ln.split()[1] for ln in ranks]


def test_search_command_in_process_writes_to_stdout(memory_folder, capsys):
    assert memory_main(["search", str(memory_folder), scenario(0, 60, 11, 6.8), "-k", "1"]) == 0
    text = capsys.readouterr().out
    assert "1 of 7 experiences" in text and "  1  1.0000  action 0" in text


def test_import_with_another_embedder_re_embeds_the_scenarios(tmp_path, memory_folder):
    out = tmp_path / "out.jsonl"
    assert memory_main(["export", str(memory_folder), str(out)]) == 0
    assert memory_main(["import", str(out), str(tmp_path / "h16"), "--embedder", "hashing",
                        "--embedder-option", "dim=16"]) == 0
    with open_store(StoreConfig(path=str(tmp_path / "h16"), embedder="hashing",
                                embedder_options={"dim": 16})) as store:
        vecs = {pid: v for pid, _, v in store.points(with_vectors=True)}
        exps = {pid: e for pid, e, _ in store.points()}
    emb = make_embedder("hashing", {"dim": 16})
    for pid, vec in vecs.items():
        np.testing.assert_allclose(vec, emb.embed([exps[pid].scenario])[0], atol=1e-6)


def test_importing_into_a_full_collection_needs_a_choice(tmp_path, memory_folder, capsys):
    out = tmp_path / "out.jsonl"
    assert memory_main(["export", str(memory_folder), str(out)]) == 0
    with pytest.raises(MemoryStoreError, match="already holds 7 experiences.*--if-exists"):
        memory_main(["import", str(out), str(memory_folder)])
    assert memory_main(["import", str(out), str(memory_folder), "--if-exists", "overwrite"]) == 0
    assert "it holds 7" in capsys.readouterr().out


def test_a_hand_written_file_imports_with_derived_ids(tmp_path):
    src = tmp_path / "mine.jsonl"
    src.write_text("\n".join(json.dumps(x) for x in [
        {"scenario": "inside the plume, c = 6.8", "reasoning": "surge", "action": 0},
        {"scenario": "outside the plume, c = 0.0", "reasoning": "cast", "action": 1,
         "id": 42}]) + "\n", encoding="utf-8")
    assert memory_main(["import", str(src), str(tmp_path / "m"), "--embedder", "hashing"]) == 0
    with open_store(StoreConfig(path=str(tmp_path / "m"), embedder="hashing")) as store:
        ids = sorted(str(pid) for pid, _, _ in store.points())
    assert len(ids) == 2 and "42" in ids


@pytest.mark.parametrize("line,words", [
    ("{not json", "not valid JSON"),
    ('{"scenario": "s", "action": "surge"}', "'action' must be an action id"),
    ('{"scenario": "", "action": 0}', "'scenario' must be a non-empty string"),
    ('{"scenario": "s", "action": 0, "id": "row-7"}', "unsigned integer or a UUID"),
])
def test_bad_import_lines_name_file_and_line(tmp_path, run_cli, line, words):
    src = tmp_path / "bad.jsonl"
    src.write_text('{"scenario": "fine", "action": 1}\n' + line + "\n", encoding="utf-8")
    status, out, err = run_cli("memory", "import", str(src), str(tmp_path / "m"), "--embedder",
                               "hashing", cache=False)
    assert status == 2
    assert f"{src}:2" in err and words in err and "Traceback" not in err


def test_reading_commands_do_not_create_folders(tmp_path, run_cli):
    missing = tmp_path / "nowhere"
    status, out, err = run_cli("memory", "list", str(missing), cache=False)
    assert status == 2 and "no memory folder" in err and "Traceback" not in err
    assert not missing.exists()


def test_a_missing_collection_lists_those_there(memory_folder, run_cli):
    status, out, err = run_cli("memory", "info", str(memory_folder), "--collection", "nope",
                               cache=False)
    assert status == 2 and "'nope'" in err and "experiences" in err and "Traceback" not in err
