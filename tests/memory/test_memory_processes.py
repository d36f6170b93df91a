"""Memories across processes: one writes, another reads; a folder another process holds is
reported clearly (library and command line); an unreachable server and a missing API key too."""

from __future__ import annotations

import json
import logging

import pytest

from oslkit.errors import ConfigError
from oslkit.net import free_port
from oslkit_plugins.memory import (MemoryLockedError, MemoryServerError, StoreConfig,
                                   open_store)

from _memdata import make_experiences

WRITER = """
import json, sys
sys.path.insert(0, {tests!r})
from _memdata import make_experiences
from oslkit_plugins.memory import StoreConfig, open_store
with open_store(StoreConfig(path={folder!r}, embedder="hashing")) as store:
    ids = store.add(make_experiences(6))
print(json.dumps(ids))
"""

HOLDER = """
import sys
from oslkit_plugins.memory import StoreConfig, open_store
store = open_store(StoreConfig(path={folder!r}, embedder="hashing"))
print("ready", flush=True)
sys.stdin.read()  # hold the folder until the test closes our stdin
store.close()
"""


def _tests_dir():
    from pathlib import Path

    return str(Path(__file__).parent)


def test_a_memory_written_by_one_process_is_read_by_another(tmp_path, run_python):
    folder = tmp_path / "mem"
    proc = run_python(WRITER.format(tests=_tests_dir(), folder=str(folder)))
    assert proc.returncode == 0, proc.stderr
    ids = json.loads(proc.stdout.strip().splitlines()[-1])
    expected = make_experiences(6)
    with open_store(StoreConfig(path=str(folder), embedder="hashing"),
                    create_if_missing=False) as store:
        assert store.count() == 6
        got = {pid: exp for pid, exp, _ in store.points()}
        assert set(got) == set(ids)
        assert sorted(got.values(), key=lambda e: e.metadata["step"]) == expected
        best = store.search_texts([expected[4].scenario], 1)[0][0]
        assert best.experience == expected[4] and best.score == pytest.approx(1.0, abs=1e-5)


def _hold(start_python, folder):
    holder = start_python(HOLDER.format(folder=str(folder)))
    line = holder.stdout.readline()
    assert line.strip() == "ready", holder.stderr.read()
    return holder


def test_a_folder_held_by_another_process_is_reported_with_what_to_do(tmp_path, start_python):
    folder = tmp_path / "mem"
    holder = _hold(start_python, folder)
    with pytest.raises(MemoryLockedError) as err:
        open_store(StoreConfig(path=str(folder), embedder="hashing", lock_timeout_s=0.5))
    text = str(err.value)
    assert str(folder) in text and "another" in text
    assert "read_only=true" in text and "url=" in text and "0.5 s" in text
    holder.stdin.close()
    assert holder.wait(timeout=60) == 0
    with open_store(StoreConfig(path=str(folder), embedder="hashing", lock_timeout_s=0)) as store:
        assert store.count() == 0  # free again once the other process let go


@pytest.mark.slow  # the same lock in-process: the test above; this one adds the CLI's message
def test_a_locked_folder_through_the_command_line_has_no_traceback(tmp_path, start_python,
                                                                   run_cli):
    folder = tmp_path / "mem"
    holder = _hold(start_python, folder)
    status, out, err = run_cli("memory", "info", str(folder), cache=False)
    assert status == 2, (out, err)
    assert "is in use by another Qdrant client" in err and str(folder) in err
    assert "Traceback" not in err
    # and for a run that uses the folder as its retriever
    status, out, err = run_cli("encoder=scenario", "retriever=qdrant", f"retriever.path={folder}",
                               "retriever.embedder=hashing", "retriever.lock_timeout_s=0",
                               "episode.trials=1", "output.progress=false")
    assert status == 2, (out, err)
    assert "is in use by another Qdrant client" in out + err
    assert "Traceback" not in out + err
    holder.stdin.close()
    holder.wait(timeout=60)


@pytest.mark.filterwarnings("ignore:Api key is used with an insecure connection")
def test_an_unreachable_server_is_a_clear_error_that_never_shows_the_key(monkeypatch, caplog):
    secret = "s3cr3t-qdrant-key-value"
    monkeypatch.setenv("OSLKIT_TEST_QDRANT_KEY", secret)
    url = f"http://127.0.0.1:{free_port()}"
    config = StoreConfig(url=url, api_key_env="OSLKIT_TEST_QDRANT_KEY", timeout_s=2,
                         embedder="hashing")
    with caplog.at_level(logging.DEBUG):
        with pytest.raises(MemoryServerError) as err:
            open_store(config)
    assert url in str(err.value) and "running" in str(err.value)
    assert secret not in str(err.value) and secret not in caplog.text


def test_a_missing_api_key_names_the_variable(monkeypatch):
    monkeypatch.delenv("OSLKIT_TEST_NO_SUCH_KEY", raising=False)
    config = StoreConfig(url="http://127.0.0.1:6333", api_key_env="OSLKIT_TEST_NO_SUCH_KEY")
    with pytest.raises(ConfigError, match="OSLKIT_TEST_NO_SUCH_KEY"):
        open_store(config)
