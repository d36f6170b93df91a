"""provenance.json: every run folder and every sweep folder says what made it — checked against
the truth (installed distributions' metadata, ``git rev-parse``, /proc/cpuinfo) on real runs
of the command line, a multirun, ``reproduce``, an interrupted run and a skipped one."""

from __future__ import annotations

import importlib.metadata as md
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import oslkit
from oslkit import provenance
from oslkit.provenance import PACKAGES, Launch, record_sweep

ROOT = Path(oslkit.__file__).resolve().parent.parent
SHORT = ["episode.trials=2", "output.plot=false", "output.progress=false"]


def _read(folder: Path) -> dict:
    return json.loads((folder / "provenance.json").read_text(encoding="utf-8"))


def _installed(name: str) -> str | None:
    try:
        return md.version(name)
    except md.PackageNotFoundError:
        return None


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                          check=True, env={"GIT_OPTIONAL_LOCKS": "0", "PATH": "/usr/bin:/bin"}
                          ).stdout


def _cpuinfo_model() -> str | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


# ----------------------------------------------------------------------------- a run
def test_a_run_records_what_made_it(run_cli, tmp_path, cache_dir):
    """Versions are the installed distributions', the commit is the checkout's, the command
    and overrides are the run's, and nothing heavy was imported to learn them."""
    head_before = _git("rev-parse", "HEAD").strip() if (ROOT / ".git").exists() else None
    args = ["+experiment=original_moth", *SHORT, f"hydra.run.dir={tmp_path / 'run'}"]
    status, out, err = run_cli(*args)
    assert status == 0, err
    record = _read(tmp_path / "run")

    assert record["format"] == provenance.FORMAT and record["kind"] == "run"
    assert record["oslkit"] == oslkit.__version__ == md.version("oslkit")
    assert record["packages"] == {name: _installed(name) for name in PACKAGES}
    assert {"torch", "transformers", "litellm", "qdrant-client", "hydra-core",
            "numpy"} <= set(record["packages"])
    assert record["python"] == ".".join(map(str, sys.version_info[:3]))
    if _cpuinfo_model():
        assert record["cpu"]["model"] == _cpuinfo_model()
    assert record["cpu"]["cores"] >= 1

    if head_before is None:
        assert record["git"] is None  # an installed copy: no commit to claim
    else:
        git = record["git"]
        assert git["checkout"] == str(ROOT)
        # others commit into this checkout: HEAD is the one before or after the run
        assert git["commit"] in {head_before, _git("rev-parse", "HEAD").strip()}
        listing = _git("status", "--porcelain")
        if listing == _git("status", "--porcelain"):  # not changing under us
            assert git["dirty"] == bool(listing.strip())
            assert git["changes"] == len([ln for ln in listing.splitlines() if ln.strip()])
            assert (git["changes_sha"] is not None) == git["dirty"]

    command = record["command"]
    assert command["argv"][1:] == [*args, f"cache_dir={cache_dir}"]  # run_cli adds the cache
    assert command["line"].startswith("python -m oslkit +experiment=original_moth ")
    assert command["cwd"] == str(tmp_path)
    assert {"+experiment=original_moth", "episode.trials=2"} <= set(command["overrides"])
    assert not any(o.startswith("hydra.") for o in command["overrides"])
    assert (record["task"], record["experiment"], record["llm"]) == ("evaluate",
                                                                     "original_moth", None)


def test_no_heavy_import_to_learn_versions():
    """Collecting imports none of the packages it reports on (startup speed)."""
    code = ("import sys; from oslkit import provenance; provenance.collect_system(); "
            "print(sorted(m for m in ('torch', 'transformers', 'litellm', 'qdrant_client', "
            "'sentence_transformers') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_an_llm_run_records_its_backend(run_cli, tmp_path):
    """The LLM as the resolved config names it (the scripted test backend: no model, no
    dtype); a run without an LLM records none (above)."""
    status, out, err = run_cli("policy=llm", "encoder=scenario", "llm_backend=scripted",
                               "llm_backend.mode=threshold", "episode.time_limit_s=4",
                               *SHORT, f"hydra.run.dir={tmp_path / 'run'}")
    assert status == 0, err
    assert _read(tmp_path / "run")["llm"] == {"backend": "scripted", "model": None,
                                               "dtype": None}


def test_the_built_backend_completes_the_record(tmp_path):
    """At ``on_run_start`` the observer adds what the built backend chose (``dtype=auto``
    resolved, the model id) to the file written at the start; runs into another folder (a
    nested session) leave it alone."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    cfg = OmegaConf.create({"task": {"name": "evaluate"}, "experiment": "x",
                            "llm_backend": {"name": "smollm2", "model_path": None,
                                            "dtype": "auto"}})
    observer = provenance.start_run(tmp_path, cfg, Launch(("oslkit/__main__.py",)))
    assert _read(tmp_path)["llm"] == {"backend": "smollm2", "model": None, "dtype": "auto"}
    backend = SimpleNamespace(model_id="torch/m.gguf:1/bfloat16", dtype="bfloat16")
    observer.on_run_start(SimpleNamespace(run_dir=tmp_path / "other",
                                          components={"llm_backend": backend}))
    assert "dtype_used" not in _read(tmp_path)["llm"]
    observer.on_run_start(SimpleNamespace(run_dir=tmp_path, components={"llm_backend": backend}))
    assert _read(tmp_path)["llm"] == {"backend": "smollm2", "model": None, "dtype": "auto",
                                      "model_id": "torch/m.gguf:1/bfloat16",
                                      "dtype_used": "bfloat16"}


def test_an_interrupted_run_has_it_too(start_cli, tmp_path):
    """Written as the run starts: a run stopped by Ctrl-C mid-way holds it."""
    proc = start_cli("+experiment=original_moth", "episode.trials=20000", "episode.batch_size=200",
                     "output.plot=false", "output.progress=false",
                     f"hydra.run.dir={tmp_path / 'run'}")
    trials = tmp_path / "run" / "trials.csv"
    deadline = time.monotonic() + 120
    while not (trials.exists() and trials.stat().st_size > 200):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no trial finished in time"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    record = _read(tmp_path / "run")
    assert record["kind"] == "run" and "episode.trials=20000" in record["command"]["overrides"]


def test_a_skipped_finished_run_keeps_its_provenance(run_cli, tmp_path):
    """``output.skip_complete`` (``reproduce --resume``) leaves a finished folder's results,
    and so the provenance that made them; a run that runs again replaces it."""
    args = ["+experiment=original_moth", *SHORT, f"hydra.run.dir={tmp_path / 'run'}"]
    assert run_cli(*args)[0] == 0
    path = tmp_path / "run" / "provenance.json"
    earlier = _read(tmp_path / "run")
    earlier["oslkit"] = "0.0.1-made-earlier"  # as if an older oslkit had made the folder
    path.write_text(json.dumps(earlier), encoding="utf-8")
    status, out, err = run_cli(*args, "output.skip_complete=true")
    assert status == 0 and "already holds this run" in out + err, err
    assert _read(tmp_path / "run")["oslkit"] == "0.0.1-made-earlier"
    status, out, err = run_cli(*args)  # no skip: the run is made again, and says so
    assert status == 0, err
    assert _read(tmp_path / "run")["oslkit"] == oslkit.__version__


# ----------------------------------------------------------------------------- sweeps
def test_a_multirun_records_the_sweep_and_every_job(run_cli, tmp_path):
    (tmp_path / "conf").mkdir()
    # a flag after the overrides: the callback's override must still join them
    args = ["--multirun", "+experiment=original_moth,flipped_moth", *SHORT,
            "hydra.sweep.dir=sweep", "--config-dir", str(tmp_path / "conf")]
    status, out, err = run_cli(*args, cache=False)
    assert status == 0, err
    sweep = _read(tmp_path / "sweep")
    assert sweep["kind"] == "sweep" and sweep["oslkit"] == oslkit.__version__
    assert sweep["packages"] == {name: _installed(name) for name in PACKAGES}
    assert sweep["command"]["argv"][1:len(args) + 1] == args
    assert sweep["command"]["line"].startswith("python -m oslkit --multirun ")
    assert [m["args"][:len(args)] for m in sweep["multiruns"]] == [args]
    for job, experiment in (("0", "original_moth"), ("1", "flipped_moth")):
        record = _read(tmp_path / "sweep" / job)
        assert record["experiment"] == experiment
        assert f"+experiment={experiment}" in record["command"]["overrides"]
        assert record["command"]["line"] == sweep["command"]["line"]  # what launched the job


def test_reproduce_records_its_own_command(run_cli, tmp_path):
    status, out, err = run_cli("reproduce", "--rows", "t4_moth,t5_moth", "--trials", "2",
                               "--out", "sweep", "output.plot=false", "output.progress=false")
    assert status == 0, err
    sweep = _read(tmp_path / "sweep")
    assert sweep["command"]["line"].startswith(
        "python -m oslkit reproduce --rows t4_moth,t5_moth --trials 2 --out sweep")
    (multirun,) = sweep["multiruns"]
    assert "+row=t4_moth,t5_moth" in multirun["args"]
    for job in ("t4_moth_s0", "t5_moth_s0"):
        assert _read(tmp_path / "sweep" / job)["command"]["line"] == sweep["command"]["line"]
    # the report shows the sweep's command and every row's provenance
    report = (tmp_path / "sweep" / "report.md").read_text(encoding="utf-8")
    assert "sweep started by**: `python -m oslkit reproduce --rows t4_moth,t5_moth" in report
    assert "do not record the version" not in report

    # --resume: another process; its jobs find their rows finished and keep their records
    jobs = {job: _read(tmp_path / "sweep" / job) for job in ("t4_moth_s0", "t5_moth_s0")}
    status, out, err = run_cli("reproduce", "--resume", "sweep", cache=False)
    assert status == 0, err
    resumed = _read(tmp_path / "sweep")
    assert resumed["command"]["line"] == "python -m oslkit reproduce --resume sweep"
    assert [e["command"]["line"] for e in resumed["earlier"]] == [sweep["command"]["line"]]
    for job, record in jobs.items():
        assert _read(tmp_path / "sweep" / job) == record


def test_a_second_multirun_of_the_same_process_is_appended_and_a_resume_keeps_the_first(
        tmp_path):
    """``reproduce`` runs its LLM rows and the others as two multiruns into one folder (one
    record, two multiruns); ``--resume`` is another process (the first record kept under
    ``earlier``)."""
    first = Launch(("oslkit/__main__.py", "reproduce"), ("--multirun", "+row=t4_llm"), "/w", 11)
    assert record_sweep(tmp_path, first) == tmp_path / "provenance.json"
    record_sweep(tmp_path, Launch(first.argv, ("--multirun", "+row=t4_moth"), "/w", 11))
    record = _read(tmp_path)
    assert [m["args"] for m in record["multiruns"]] == [["--multirun", "+row=t4_llm"],
                                                        ["--multirun", "+row=t4_moth"]]
    resume = Launch(("oslkit/__main__.py", "reproduce", "--resume", "x"), ("--multirun",),
                    "/w", 12)
    record_sweep(tmp_path, resume)
    record = _read(tmp_path)
    assert record["command"]["line"] == "python -m oslkit reproduce --resume x"
    assert [e["command"]["pid"] for e in record["earlier"]] == [11]
    assert len(record["earlier"][0]["multiruns"]) == 2
    assert not list(tmp_path.glob(".provenance.json.*.tmp"))  # written atomically


# ----------------------------------------------------------------------------- the parts
def test_git_state_of_a_checkout_and_of_none(tmp_path, monkeypatch):
    repo = tmp_path / "repo"
    repo.mkdir()
    env = {"PATH": "/usr/bin:/bin", "GIT_CONFIG_GLOBAL": "/dev/null", "HOME": str(tmp_path)}

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True,
                              text=True, env=env).stdout

    git("init", "-q")
    (repo / "a.txt").write_text("one\n")
    git("add", "a.txt")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    clean = provenance.git_state(repo)
    assert clean["commit"] == git("rev-parse", "HEAD").strip()
    assert (clean["dirty"], clean["changes"], clean["changes_sha"]) == (False, 0, None)
    (repo / "a.txt").write_text("two\n")
    dirty = provenance.git_state(repo)
    (repo / "a.txt").write_text("three\n")
    other = provenance.git_state(repo)
    assert dirty["dirty"] and dirty["changes"] == 1 and dirty["changes_sha"]
    assert other["changes_sha"] != dirty["changes_sha"]  # two dirty trees told apart
    # no git on PATH: recorded as unknown, never raised
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    broken = provenance.git_state(repo)
    assert broken["commit"] is None and "error" in broken


def test_the_command_line_as_typed():
    assert Launch(("/x/oslkit/__main__.py", "-m", "a=1,2", "b=x y")).line == \
        "python -m oslkit -m a=1,2 'b=x y'"
    assert Launch(("/venv/bin/oslkit", "reproduce")).line == "oslkit reproduce"
    # oslkit run from Python (a test, a notebook): oslkit's own arguments
    assert Launch(("/venv/bin/pytest", "-k", "x"), ("+experiment=a",)).line == \
        "python -m oslkit +experiment=a"


@pytest.mark.slow  # converts and loads the bundled model: ~35 s from an empty cache
def test_dtype_auto_records_the_dtype_chosen(run_cli, tmp_path):
    """``llm_backend=smollm2`` (dtype auto): the dtype the backend resolved on this CPU."""
    torch = pytest.importorskip("torch")
    from oslkit_plugins.llm.torch_model import resolve_dtype

    status, out, err = run_cli("policy=llm", "encoder=scenario", "llm_backend=smollm2",
                               "episode.time_limit_s=2", "episode.trials=1", "output.plot=false",
                               "output.progress=false", f"hydra.run.dir={tmp_path / 'run'}",
                               timeout=600)
    assert status == 0, err[-3000:]
    llm = _read(tmp_path / "run")["llm"]
    assert (llm["backend"], llm["dtype"]) == ("smollm2", "auto")
    assert llm["dtype_used"] == resolve_dtype("auto", torch) in ("bfloat16", "float32")
    assert llm["model_id"].endswith("/" + llm["dtype_used"])
