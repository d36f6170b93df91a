"""``python -m oslkit hardware …``: the robot's sensors from the command line.

One module per subcommand, listed in :data:`SUBCOMMANDS` (name → module, help): each module
has ``add_arguments(parser)`` and ``run(args, out) -> int``. A new subcommand is a module and
one line here.

* ``hardware calibrate-mq3 --port P [--clean-air-s 30] [--reference-ppm X] --out FILE``
  (:mod:`.calibrate`);
* ``hardware log --device mq3|windsonic --port P [--duration-s S] [--out FILE.csv]``
  (:mod:`.bench_log`);
* ``hardware check [--seconds 3] [--master-uri URI] [--mq3-port P] [--windsonic-port P]
  [--calibration FILE] [--no-ros] [--json]`` (:mod:`.check`): the pre-flight check before a
  session on the robot (exit 0: every required item passed; 1: something required is missing).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence, TextIO

__all__ = ["SUBCOMMANDS", "main"]

#: subcommand → (module, relative to this package; one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "calibrate-mq3": (".calibrate", "measure the MQ-3's clean-air baseline and its gain against "
                                    "a reference; write the YAML file mq3_serial reads"),
    "log": (".bench_log", "print (or write as CSV) a serial sensor's readings and drop counters"),
    "check": (".check", "the pre-flight check before a session on the robot: the ROS master, "
                        "topic rates and ages, the clocks, serial devices, the MQ-3 calibration "
                        "(exit 1 when a required item fails)"),
}


def _parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    parser = argparse.ArgumentParser(
        prog="python -m oslkit hardware",
        description="The robot's sensors and its ROS connection; see docs/hardware.md.")
    sub = parser.add_subparsers(dest="subcommand", required=True, metavar="SUBCOMMAND")
    modules = {}
    for name, (module, text) in SUBCOMMANDS.items():
        mod = importlib.import_module(module, __package__)
        mod.add_arguments(sub.add_parser(name, help=text, description=text))
        modules[name] = mod
    return parser, modules


def main(argv: Sequence[str], out: TextIO | None = None) -> int:
    """Entry point of the ``hardware`` command; returns the exit status."""
    parser, modules = _parser()
    args = parser.parse_args(list(argv))
    return modules[args.subcommand].run(args, out or sys.stdout)
