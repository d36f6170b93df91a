"""The memories in the cache folder: ``memory list`` / ``memory info`` with no memory list them
(one built by the real first-use builder, one imported, one folder that is not a memory, one
held by another process), and ``search`` / ``export`` / ``info`` / ``list`` take their names."""

from __future__ import annotations

import fcntl
import json
import os
import re
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from oslkit.types import Experience
from oslkit_plugins.memory import StoreConfig, open_store
from oslkit_plugins.memory.catalog import build_files, resolve, scan
from oslkit_plugins.memory.cli import main as memory_main
from oslkit_plugins.memory.errors import MemoryStoreError
from oslkit_plugins.memory.retriever import QdrantConfig, build_memory_folder

from _memdata import make_experiences, scenario

#: what the fixture gives the first-use build: 2 short episodes of the counter-turning moth
#: (its policy option, not the component name ``moth``, is what the listing should show)
TINY_BUILD = ["policy=moth_alternate", "episode.trials=2", "episode.time_limit_s=10"]
BUILT_FROM = "build_memory: windtunnel, moth_alternate, 2 episodes"


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """A cache folder laid out as runs leave it: ``windtunnel_moth`` built on first use (the
    real builder command, in a child process, with its build log), ``imported`` written
    directly (no build log; its experiences say where they came from), a folder that is not a
    memory, an interrupted build's work folder and an orphaned build log."""
    cache = tmp_path_factory.mktemp("catalog-cache")
    root = cache / "memory"
    config = QdrantConfig(path=str(root / "windtunnel_moth"), embedder="hashing",
                          build_if_missing=True, build_overrides=TINY_BUILD)
    build_memory_folder(root / "windtunnel_moth", config, cache)
    exps = [Experience(e.scenario, e.reasoning, e.action,
                       {**e.metadata, "experiment": "original_moth", "plume_source": "windtunnel"})
            for e in make_experiences(5)]
    with open_store(StoreConfig(path=str(root / "imported"), embedder="hashing",
                                embedder_options={"dim": 32})) as store:
        store.add(exps)
    (root / "notes").mkdir()
    (root / "notes" / "todo.txt").write_text("not a memory\n")
    (root / ".stale.building").mkdir()
    (root / "orphan.build-log").mkdir()
    return cache


def _count(folder: Path) -> int:
    with open_store(StoreConfig(path=str(folder), embedder="hashing"),
                    create_if_missing=False) as store:
        return store.count()


def _rows(text: str) -> dict[str, dict[str, str]]:
    """The listing's table as {name: {column: cell}}."""
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("name "))
    header = re.split(r"\s{2,}", lines[start].strip())
    rows = {}
    for ln in lines[start + 1:]:
        if not ln.strip() or ln.startswith("Use one by name"):
            continue
        cells = re.split(r"\s{2,}", ln.strip())
        row = dict(zip(header + ["note"], cells))
        rows[row["name"]] = row
    return rows


def _memory_cli(*args: str, cache: Path | None = None, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONIOENCODING="utf-8", NO_COLOR="1")
    if cache is not None:
        env["OSLKIT_CACHE_DIR"] = str(cache)
    return subprocess.run([sys.executable, "-m", "oslkit", "memory", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, encoding="utf-8", timeout=120)


def test_list_without_a_memory_lists_the_cache_folder(cache, run_cli):
    status, out, err = run_cli("memory", "list", "--cache-dir", str(cache), cache=False)
    assert status == 0, err
    assert out.startswith(f"3 memories in {cache / 'memory'}:")
    rows = _rows(out)
    assert sorted(rows) == ["imported", "notes", "windtunnel_moth"]  # no work folder, no log
    built = rows["windtunnel_moth"]
    summary = build_files(cache / "memory" / "windtunnel_moth").log_dir / "memory_summary.json"
    stored = json.loads(summary.read_text())["total_in_collection"]
    assert int(built["experiences"]) == stored == _count(cache / "memory" / "windtunnel_moth") > 0
    assert built["embedder"] == "hashing 256-d"
    assert built["built from"] == BUILT_FROM
    assert re.fullmatch(r"\d+\.\d kB", built["size"])
    assert built["built"] == datetime.fromtimestamp(summary.stat().st_mtime).strftime(
        "%Y-%m-%d %H:%M")
    assert "note" not in built
    imported = rows["imported"]
    assert (imported["experiences"], imported["embedder"], imported["built from"]) == (
        "5", "hashing 32-d", "original_moth: windtunnel")
    assert rows["notes"]["experiences"] == "–" and rows["notes"]["note"].startswith("not a memory")


def test_info_without_a_memory_finds_the_cache_folder_as_runs_do(cache, tmp_path):
    done = _memory_cli("info", cache=cache, cwd=tmp_path)  # OSLKIT_CACHE_DIR, as runs read it
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"3 memories in {cache / 'memory'}:")
    assert sorted(_rows(done.stdout)) == ["imported", "notes", "windtunnel_moth"]


def test_an_empty_cache_says_where_it_looked_and_how_memories_are_made(tmp_path, run_cli):
    status, out, err = run_cli("memory", "list", "--cache-dir", str(tmp_path / "empty"),
                               cache=False)
    assert status == 0, err
    first, hint = out.splitlines()
    assert first == f"no memories in {tmp_path / 'empty' / 'memory'}"
    assert "+experiment=original_3shot" in hint and "+experiment=build_memory" in hint
    assert "--cache-dir" in hint and not (tmp_path / "empty").exists()


def test_search_export_info_and_list_take_a_memory_name(cache, tmp_path, capsys):
    folder = cache / "memory" / "windtunnel_moth"
    n = _count(folder)
    query = scenario(0, 60, 11, 6.8)
    assert memory_main(["search", "windtunnel_moth", query, "-k", "2", "--cache-dir",
                        str(cache)]) == 0
    by_name = capsys.readouterr().out
    assert memory_main(["search", str(folder), query, "-k", "2"]) == 0
    assert by_name == capsys.readouterr().out and f"2 of {n} experiences" in by_name
    out = tmp_path / "out.jsonl"
    assert memory_main(["export", "windtunnel_moth", str(out), "--cache-dir", str(cache)]) == 0
    assert f"exported {n} experiences from the memory folder {folder}" in capsys.readouterr().out
    assert len(out.read_text().splitlines()) == n + 1  # the header, then one line each
    assert memory_main(["info", "windtunnel_moth", "--cache-dir", str(cache)]) == 0
    info = capsys.readouterr().out
    assert f"experiences: {n}\n" in info
    assert f"built from:  {BUILT_FROM}\n" in info
    assert f"(build log: {build_files(folder).log_dir})" in info
    assert memory_main(["list", "imported", "--cache-dir", str(cache), "--limit", "1"]) == 0
    assert capsys.readouterr().out.startswith("5 experiences in collection 'experiences'")


def test_an_unknown_name_lists_the_memories_there(cache, run_cli):
    status, out, err = run_cli("memory", "search", "windtunnel", "concentration 6.8",
                               "--cache-dir", str(cache), cache=False)
    assert status == 2 and "Traceback" not in err
    assert "no memory named 'windtunnel'" in err and str(cache / "memory") in err
    assert "imported, notes, windtunnel_moth" in err


def test_a_path_wins_over_a_name_and_a_missing_path_stays_a_path(cache, tmp_path, monkeypatch):
    root = cache / "memory"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "imported").mkdir()
    assert resolve("imported", root) == "imported"
    assert resolve("windtunnel_moth", root) == str(root / "windtunnel_moth")
    assert resolve("./nowhere", root) == "./nowhere"
    assert resolve("http://localhost:6333", root) == "http://localhost:6333"
    with pytest.raises(MemoryStoreError, match="there are none yet.*build_memory"):
        resolve("windtunnel_moth", tmp_path / "no-cache" / "memory")


def test_a_memory_another_process_holds_is_listed_as_in_use(cache, start_python, capsys):
    root = cache / "memory"
    holder = start_python(f"""
        import sys
        from oslkit_plugins.memory import StoreConfig, open_store
        store = open_store(StoreConfig(path={str(root / 'windtunnel_moth')!r}, embedder="hashing"))
        print("ready", flush=True)
        sys.stdin.read()
        store.close()
        """)
    assert holder.stdout.readline().strip() == "ready"
    try:
        assert memory_main(["list", "--cache-dir", str(cache)]) == 0
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    row = _rows(capsys.readouterr().out)["windtunnel_moth"]
    assert row["note"] == "in use by another process"
    # what the folder and the build log say, without opening the folder
    assert int(row["experiences"]) == _count(root / "windtunnel_moth")
    assert row["embedder"] == "hashing 256-d"
    assert row["built from"] == BUILT_FROM


def test_a_memory_being_built_is_listed_as_such(tmp_path):
    root = tmp_path / "memory"
    files = build_files(root / "arena_moth")
    files.building.mkdir(parents=True)
    assert scan(root) == []  # a work folder nobody builds in: an interrupted build
    with open(files.lock, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        (entry,) = scan(root)
    assert (entry.name, entry.note) == ("arena_moth", "being built by a run now")


def test_a_build_reads_the_same_from_its_log_and_from_its_experiences(cache, tmp_path, run_cli):
    """The same build described one way wherever it is shown: the listing of a copy of the
    first-use build without its build log reads the experiences' own metadata, and says what
    the build log says."""
    import shutil

    copy = tmp_path / "cache" / "memory" / "copied"
    shutil.copytree(cache / "memory" / "windtunnel_moth", copy)
    assert not build_files(copy).log_dir.exists()
    status, out, err = run_cli("memory", "list", "--cache-dir", str(tmp_path / "cache"),
                               cache=False)
    assert status == 0, err
    assert _rows(out)["copied"]["built from"] == BUILT_FROM


def test_build_memory_without_an_encoder_is_one_clear_error(run_cli, tmp_path):
    status, out, err = run_cli("task=build_memory", "episode.trials=1",
                               f"task.path={tmp_path / 'm'}", "task.embedder=hashing")
    assert status == 2, out + err
    assert "encoder=none; set encoder=scenario" in out + err
