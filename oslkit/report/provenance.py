"""What made each job, as the report shows it: a compact line per table row, the full table of
every job, and the differences between the rows of one table.

Reads the ``provenance.json`` that :mod:`oslkit.provenance` writes into every run and sweep
folder; a folder made before oslkit recorded it says "not recorded".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["COMPARED", "NOT_RECORDED", "Difference", "compact", "details", "differences",
           "describe_sweep", "difference_notes", "git_text", "llm_dtype", "llm_model",
           "packages_text"]

NOT_RECORDED = "not recorded"
NOT_INSTALLED = "not installed"
#: digits of a commit shown (the full one is in provenance.json)
SHORT_COMMIT = 10


def git_text(record: Mapping[str, Any]) -> str:
    """``e29a992e71``, ``e29a992e71 + 6 uncommitted changes (93e1f1ede9ff)``, ``not a git
    checkout`` or ``unknown (…)``."""
    git = record.get("git")
    if git is None:
        return "not a git checkout"
    if not isinstance(git, Mapping) or not git.get("commit"):
        why = git.get("error") if isinstance(git, Mapping) else None
        return "unknown" + (f" ({why})" if why else "")
    text = str(git["commit"])[:SHORT_COMMIT]
    if git.get("dirty"):
        n = git.get("changes")
        text += (f" + {n} uncommitted change{'s' if n != 1 else ''}" if isinstance(n, int)
                 else " + uncommitted changes")
        if git.get("changes_sha"):
            text += f" ({git['changes_sha']})"
    return text


def _llm(record: Mapping[str, Any]) -> Mapping[str, Any] | None:
    llm = record.get("llm")
    return llm if isinstance(llm, Mapping) else None


def llm_model(record: Mapping[str, Any]) -> str | None:
    """``smollm2: torch/SmolLM2-135M-Instruct.Q4_1.gguf:98362432/bfloat16``: the backend and
    the model it ran (its model id once built, else what the config names); None: no LLM."""
    llm = _llm(record)
    if llm is None:
        return None
    model = llm.get("model_id") or llm.get("model")
    return f"{llm.get('backend', '?')}" + (f": {model}" if model else "")


def llm_dtype(record: Mapping[str, Any]) -> str | None:
    """The dtype the backend ran in (``bfloat16``), ``auto (not resolved: …)`` where the run
    stopped before the model loaded, None where the backend has none."""
    llm = _llm(record)
    if llm is None:
        return None
    if llm.get("dtype_used"):
        return str(llm["dtype_used"])
    if llm.get("dtype"):
        return str(llm["dtype"]) + (" (the model never loaded)" if llm["dtype"] == "auto" else "")
    return None


def packages_text(record: Mapping[str, Any]) -> str:
    packages = record.get("packages")
    if not isinstance(packages, Mapping):
        return NOT_RECORDED
    there = [f"{name} {v}" for name, v in packages.items() if v]
    missing = [name for name, v in packages.items() if not v]
    return ", ".join(there) + (f" ({NOT_INSTALLED}: {', '.join(missing)})" if missing else "")


def _cpu(record: Mapping[str, Any]) -> str:
    cpu = record.get("cpu")
    if not isinstance(cpu, Mapping):
        return NOT_RECORDED
    cores = cpu.get("cores")
    return f"{cpu.get('model') or '?'}" + (f", {cores} cores" if cores else "")


def _command(record: Mapping[str, Any]) -> str:
    command = record.get("command")
    return str(command.get("line") or "") if isinstance(command, Mapping) else ""


#: (key, label) of what is compared between the rows of a table; the LLM's only between rows
#: that have one (a moth row beside an LLM row is no difference)
COMPARED: tuple[tuple[str, str], ...] = (
    ("oslkit", "oslkit version"), ("git", "git commit"), ("python", "Python"),
    ("llm_model", "LLM model"), ("llm_dtype", "LLM dtype"))
_LLM_KEYS = {"llm_model", "llm_dtype"}


def _compared(record: Mapping[str, Any]) -> dict[str, str | None]:
    """The compared values of one record (packages as ``pkg:<name>``)."""
    out: dict[str, str | None] = {"oslkit": str(record.get("oslkit") or "?"),
                                  "git": git_text(record),
                                  "python": str(record.get("python") or "?"),
                                  "llm_model": llm_model(record), "llm_dtype": llm_dtype(record)}
    packages = record.get("packages")
    if isinstance(packages, Mapping):
        for name, version in packages.items():
            out[f"pkg:{name}"] = str(version) if version else NOT_INSTALLED
    return out


def _label(key: str) -> str:
    return key[4:] if key.startswith("pkg:") else dict(COMPARED).get(key, key)


@dataclass(frozen=True)
class Difference:
    """One thing the rows of a table were made with differently: its label (``torch``,
    ``git commit``), the key, and each value with the jobs that had it."""

    key: str
    label: str
    values: tuple[tuple[str, tuple[str, ...]], ...]

    def text(self) -> str:
        parts = [f"{value} ({'job' if len(jobs) == 1 else 'jobs'} {', '.join(jobs)})"
                 for value, jobs in self.values]
        return f"{self.label}: " + "; ".join(parts)


def differences(jobs: Sequence[tuple[str, Mapping[str, Any] | None]]) -> list[Difference]:
    """What differs between the given (job name, provenance) pairs; jobs without provenance
    are left out (see :func:`difference_notes`)."""
    recorded = [(name, _compared(rec)) for name, rec in jobs if rec is not None]
    keys = list(dict.fromkeys(k for _, values in recorded for k in values))
    out = []
    for key in keys:
        seen: dict[str, list[str]] = {}
        for name, values in recorded:
            value = values.get(key)
            if key in _LLM_KEYS and value is None:
                continue  # no LLM in this job
            shown = NOT_RECORDED if value is None and key.startswith("pkg:") else value
            seen.setdefault(str(shown), []).append(name)
        if len(seen) > 1:
            out.append(Difference(key, _label(key),
                                  tuple((v, tuple(names)) for v, names in seen.items())))
    return out


def difference_notes(jobs: Sequence[tuple[str, Mapping[str, Any] | None]]) -> list[str]:
    """Sentences for a table: what its rows were made with differently, and which rows say
    nothing of it (a folder from before provenance.json)."""
    notes = []
    diffs = differences(jobs)
    if diffs:
        labels = [d.label for d in diffs]
        named = (", ".join(labels[:-1]) + " and " + labels[-1]) if len(labels) > 1 else labels[0]
        notes.append(f"The rows of this table were made with different {named} — "
                     + " — ".join(d.text() for d in diffs) + ".")
    unrecorded = [name for name, rec in jobs if rec is None]
    if unrecorded and len(unrecorded) < len(jobs):
        notes.append(f"What made {'job' if len(unrecorded) == 1 else 'jobs'} "
                     f"{', '.join(unrecorded)} is {NOT_RECORDED} (no provenance.json): "
                     "whether it was made with the same versions as the other rows is unknown.")
    return notes


def compact(record: Mapping[str, Any] | None, also: Iterable[str] = ()) -> str:
    """One line per row: ``oslkit 0.1.0 @ e29a992e71 + 2 uncommitted changes (…)`` and the
    LLM's model and dtype, plus the values of ``also`` (the keys that differ in the table)."""
    if record is None:
        return NOT_RECORDED
    values = _compared(record)
    parts = [f"oslkit {values['oslkit']} @ {values['git']}"]
    model, dtype = values["llm_model"], values["llm_dtype"]
    if model:
        parts.append(model + (f" ({dtype})" if dtype and dtype not in model else ""))
    for key in also:
        if key in ("oslkit", "git", "llm_model") or (key == "llm_dtype" and model):
            continue
        if values.get(key) is not None:
            parts.append(f"{_label(key)} {values[key]}")
    return "; ".join(parts)


def details(record: Mapping[str, Any] | None) -> dict[str, str]:
    """The full provenance of one job, for the report's provenance table."""
    if record is None:
        return {k: NOT_RECORDED if k == "oslkit" else "" for k in
                ("oslkit", "git commit", "packages", "Python", "CPU", "LLM", "dtype",
                 "command")}
    return {"oslkit": str(record.get("oslkit") or "?"), "git commit": git_text(record),
            "packages": packages_text(record), "Python": str(record.get("python") or "?"),
            "CPU": _cpu(record), "LLM": llm_model(record) or "—",
            "dtype": llm_dtype(record) or "—", "command": _command(record)}


def describe_sweep(record: Mapping[str, Any] | None) -> str | None:
    """The sweep folder's own provenance in a sentence (its command, oslkit, commit, when);
    None where the folder has none."""
    if record is None:
        return None
    command = record.get("command") if isinstance(record.get("command"), Mapping) else {}
    text = f"`{_command(record)}`"
    if command.get("cwd"):
        text += f" in {command['cwd']}"
    text += f", oslkit {record.get('oslkit') or '?'} @ {git_text(record)}"
    if record.get("written"):
        text += f", {record['written']}"
    runs = record.get("multiruns")
    if isinstance(runs, list) and len(runs) > 1:
        text += f" ({len(runs)} multiruns into this folder)"
    earlier = record.get("earlier")
    if isinstance(earlier, list) and earlier:
        text += "; earlier: " + "; ".join(
            f"`{_command(e)}` ({e.get('written', '?')})" for e in earlier
            if isinstance(e, Mapping))
    return text
