"""The machine a benchmark ran on, in one line, for the figures it prints.

A figure in the docs is only worth what its machine and its moment were: the CPU model, its
family/model (``/proc/cpuinfo`` says only "AMD EPYC" on the VMs this project runs on, across
several generations), the cores, whether it computes bfloat16 natively (the bundled LLM then
runs in bfloat16), the load averages (the machine is shared) and the date. Benchmarks print
:func:`describe` with their figures, so that whoever copies a figure into the docs has the
line to copy beside it.

``python benchmarks/machine.py`` prints it alone.
"""

from __future__ import annotations

import datetime
import os
import platform
from pathlib import Path


def cpuinfo() -> dict[str, str]:
    """The first processor's fields of ``/proc/cpuinfo`` (empty where there is none)."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {}
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            break  # the first processor's block ends at its blank line
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    return fields


def cpu_model() -> str:
    """``AMD EPYC (family 26, model 2, 2.6 GHz, AVX512-BF16)``: the name, and what tells its
    generations apart; ``platform.processor()`` where there is no ``/proc/cpuinfo``."""
    info = cpuinfo()
    name = info.get("model name") or platform.processor() or platform.machine()
    details = []
    if "cpu family" in info:
        details.append(f"family {info['cpu family']}, model {info.get('model', '?')}")
    try:
        details.append(f"{float(info['cpu MHz']) / 1000:.1f} GHz")
    except (KeyError, ValueError):
        pass
    flags = set(info.get("flags", "").split())
    native_bf16 = sorted({"avx512_bf16", "amx_bf16"} & flags)
    details.append("+".join(f.upper().replace("_", "-") for f in native_bf16) if native_bf16
                   else "no native bfloat16")
    return f"{name} ({', '.join(details)})"


def load() -> str:
    """The 1-, 5- and 15-minute load averages, ``load 0.42 / 0.80 / 1.10``."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:  # pragma: no cover - not on Linux
        return "load n/a"
    return f"load {one:.2f} / {five:.2f} / {fifteen:.2f}"


def describe() -> str:
    """One line: the CPU, the cores, Python, the load averages now and the date."""
    cores = os.cpu_count() or 0
    return (f"{cpu_model()}, {cores} core{'s' * (cores != 1)}, Python "
            f"{platform.python_version()}; {load()} (1/5/15 min); "
            f"{datetime.date.today().isoformat()}")


if __name__ == "__main__":
    print(describe())
