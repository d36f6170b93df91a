"""The offline default end to end: the real SmolLM2-135M-Instruct served by llama-cpp-python's
server on 127.0.0.1, called through litellm (nothing mocked), and the server's life cycle: it
starts, answers, stops on close(), and never outlives the process that started it."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from oslkit.interfaces import BuildContext
from oslkit.testing import check_llm_backend, make_observation
from oslkit.types import ChatRequest, Retrieved
from oslkit_plugins.llm import server as server_mod
from oslkit_plugins.llm.local import LocalConfig, LocalLLMBackend
from oslkit_plugins.llm.encoder import ScenarioConfig, ScenarioEncoder
from oslkit_plugins.llm.policy import LLMPolicy, LLMPolicyConfig
from oslkit_plugins.llm.server import LlamaServer, ServerError, bundled_model_path



def _installed() -> bool:
    try:
        bundled_model_path()
    except FileNotFoundError:
        return False
    return not server_mod.missing_server_packages()


pytestmark = pytest.mark.skipif(not _installed(), reason="the local model server or the "
                                "bundled model is not installed (pip install 'oslkit[local]')")


def short(n: int, max_tokens: int = 12) -> list[ChatRequest]:
    return [ChatRequest([{"role": "user", "content": f"Reply with the number {i}."}],
                        {"max_tokens": max_tokens}) for i in range(n)]


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def refused(api_base: str) -> bool:
    host, port = api_base.split("//")[1].split("/")[0].split(":")
    with socket.socket() as s:
        s.settimeout(2)
        return s.connect_ex((host, int(port))) != 0


@pytest.fixture(scope="module")
def local(tmp_path_factory) -> LocalLLMBackend:
    ctx = BuildContext(slot="llm_backend", rng=np.random.default_rng(0),
                       cache_dir=tmp_path_factory.mktemp("llm-cache"))
    backend = LocalLLMBackend(LocalConfig(cache=False), ctx)
    yield backend
    backend.close()
    assert not any(s.running for s in backend.servers)


def test_the_bundled_model_answers_a_batch_through_litellm(local):
    out = local.complete(short(3))
    assert [c.error for c in out] == [None] * 3
    assert all(c.text.strip() for c in out)
    assert all(c.prompt_tokens > 5 and 0 < c.completion_tokens <= 12 for c in out)
    assert all(c.latency_s > 0 and not c.cached for c in out)
    assert all(s.api_base.startswith("http://127.0.0.1:") for s in local.servers)
    check_llm_backend(local)


def test_the_llm_policy_decides_with_the_real_model(local):
    n = 2
    encoder = ScenarioEncoder(ScenarioConfig(), BuildContext(slot="encoder", rng=np.random.default_rng(0)))
    ctx = BuildContext(slot="policy", rng=np.random.default_rng(0), components={"llm_backend": local})
    policy = LLMPolicy(LLMPolicyConfig(max_tokens=24), ctx)
    obs = make_observation(n)
    policy.reset(n)
    d = policy.decide(obs, encoder.encode(obs), Retrieved.empty(n))
    assert set(d.actions.tolist()) <= {0, 1}
    assert all(e is None for e in d.info["llm_error"])
    assert all(r[0].strip() for r in d.info["replies"])  # the model said something
    assert (d.info["prompt_tokens"] > 100).all()  # the system prompt and the scenario


def test_the_answer_grammar_makes_every_reply_readable(local):
    """With the default grammar the bundled model ends every reply of a real 3-shot prompt
    with the paper's answer line, so nothing is re-asked (free text often holds id 2 or 3)."""
    from oslkit.types import Experience
    from oslkit_plugins.llm.decoder import decode_action
    from oslkit_plugins.llm.prompts import PromptConfig, build_messages

    shots = [Experience(scenario=f"Frame 0: the robot is at position ({x}, {y}). The odor "
                        f"concentration at the robot is {c:.2f}. The wind speed is 0.50 m/s and "
                        "the wind blows toward 0 degrees.", reasoning=r, action=a)
             for x, y, c, r, a in [
                 (150, 20, 3.0, "The concentration is above the threshold: surge.", 0),
                 (160, 60, 0.0, "The concentration is below the threshold: cast.", 1),
                 (120, 10, 1.4, "The concentration is above the threshold: surge.", 0)]]
    requests = [ChatRequest(build_messages(
        f"Frame 3: the robot is at position ({x}, -40). The odor concentration at the robot is "
        f"{c:.2f}. The wind speed is 0.50 m/s and the wind blows toward 0 degrees.",
        shots, PromptConfig()), {"max_tokens": 120}) for x, c in [(170, 0.0), (140, 2.5), (130, 0.3)]]
    replies = local.complete(requests)
    assert [c.error for c in replies] == [None] * 3
    for c in replies:
        assert decode_action(c.text).method == "paper", c.text
        assert c.text.rstrip()[-6:-1] == "#### "


def test_a_url_uses_the_running_server_and_starts_none(local, tmp_path):
    ctx = BuildContext(slot="llm_backend", rng=np.random.default_rng(0), cache_dir=tmp_path)
    other = LocalLLMBackend(LocalConfig(url=local.servers[0].api_base, cache=True), ctx)
    try:
        assert other.servers == []
        first = other.complete(short(1))
        assert first[0].error is None and first[0].text.strip()
        again = other.complete(short(1))  # the cache works for the local path too
        assert again[0].cached and again[0].text == first[0].text
    finally:
        other.close()
    assert all(s.running for s in local.servers)  # closing it left the shared server alone


def test_close_stops_the_server(tmp_path):
    ctx = BuildContext(slot="llm_backend", rng=np.random.default_rng(0), cache_dir=tmp_path)
    backend = LocalLLMBackend(LocalConfig(replicas=1, cache=False), ctx)
    server = backend.servers[0]
    base, pid = server.api_base, server.proc.pid
    assert alive(pid) and not refused(base)
    backend.close()
    assert not alive(pid) and refused(base)
    assert server not in server_mod._LIVE


def test_a_file_that_is_no_model_fails_fast_with_the_server_output(tmp_path):
    bad = tmp_path / "broken.gguf"
    bad.write_bytes(b"this is not a gguf file" * 100)
    ctx = BuildContext(slot="llm_backend", rng=np.random.default_rng(0), cache_dir=tmp_path)
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="exited with status") as err:
        LocalLLMBackend(LocalConfig(model_path=str(bad), replicas=1, ready_timeout_s=60), ctx)
    assert time.monotonic() - t0 < 60
    assert "Failed to load model" in str(err.value)  # the server's own words
    log = Path(str(err.value).split("its whole output: ")[1].rstrip(")"))
    assert "Traceback" in log.read_text()  # kept for a closer look
    log.unlink()
    assert not [s for s in server_mod._LIVE if s.model_path == bad]  # nothing left running


def test_a_server_that_is_not_ready_in_time_is_stopped(tmp_path):
    server = LlamaServer(bundled_model_path(), ready_timeout_s=0.05)
    with pytest.raises(ServerError, match="did not answer within 0.05 s") as err:
        server.start()
    assert not server.running and server not in server_mod._LIVE
    Path(str(err.value).split("its whole output: ")[1].rstrip(")")).unlink()  # named, so kept


def test_a_missing_model_path_is_a_config_error(tmp_path):
    with pytest.raises(ValueError, match="not a file"):
        LocalConfig(model_path=str(tmp_path / "nope.gguf"))


# what LocalLLMBackend does with its servers (close() stops them), without litellm's import time
CHILD = textwrap.dedent("""
    import time
    from oslkit_plugins.llm.server import LlamaServer, bundled_model_path
    servers = [LlamaServer(bundled_model_path()) for _ in range(2)]
    try:
        for s in servers:
            s.launch()
        for s in servers:
            s.wait_ready()
        print(" ".join(str(s.proc.pid) for s in servers), flush=True)
        print(" ".join(str(s._log_path) for s in servers), flush=True)
        time.sleep(120)
    finally:
        for s in servers:
            s.stop()
""")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_no_server_outlives_the_process_that_started_it(tmp_path, sig):
    if sig == signal.SIGKILL and not sys.platform.startswith("linux"):
        pytest.skip("a killed parent is covered by Linux's parent-death signal only")
    proc = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = proc.stdout.readline()  # the server pids, once they are ready
        pids = [int(p) for p in line.split()]
        logs = [Path(p) for p in proc.stdout.readline().split()]
        assert all(log.is_file() for log in logs)
        assert pids and all(alive(p) for p in pids), proc.stderr.read() if proc.poll() is not None else line
        proc.send_signal(sig)
        proc.wait(timeout=60)
        deadline = time.monotonic() + 30
        while any(alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(alive(p) for p in pids)
        assert not any(log.exists() for log in logs)  # no temporary file is left either
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        for stream in (proc.stdout, proc.stderr):
            stream.close()
