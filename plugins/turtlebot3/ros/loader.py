"""Importing ROS 1 (rospy and message packages) into oslkit's Python, lazily.

Debian bookworm packages ROS 1 for its own Python 3.11 (``/usr/lib/python3/dist-packages``), not
for a virtual environment. Nothing here puts that folder on ``sys.path`` at startup: when a ROS
component is built, :func:`load_rospy` first tries a plain ``import rospy`` (a sourced ROS
workspace, a ``PYTHONPATH`` the user set) and only if that fails **appends** the first folder of
:data:`SEARCH_PATHS` (or of ``OSLKIT_ROS1_PYTHONPATH``, ``os.pathsep``-separated) that holds
``rospy``. Appended, so every package the venv has (numpy, yaml, …) keeps winning; only in a
process that builds a ROS component, so ``pip`` and a run without ROS never see Debian's
packages. docs/ros.md has the recipe; docs/design-notes.md says why not a ``.pth`` file.
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
from pathlib import Path
from types import ModuleType

from oslkit.extras import MissingDependencyError

__all__ = ["APT_INSTALL", "PATH_ENV", "SEARCH_PATHS", "load_message", "load_rospy"]

log = logging.getLogger(__name__)

#: the Debian bookworm packages oslkit's ROS 1 bridge uses (docs/ros.md)
APT_PACKAGES = ("python3-rospy", "python3-rosmaster", "python3-roslaunch", "rosout",
                "python3-geometry-msgs", "python3-nav-msgs", "python3-std-msgs",
                "python3-rosgraph-msgs", "python3-diagnostic-msgs")
APT_INSTALL = "apt-get install " + " ".join(APT_PACKAGES)

#: where the ROS 1 Python packages live when they are not importable already: Debian's
#: packages, then a ROS Noetic install (whose Python is 3.8: only pure-Python modules work)
SEARCH_PATHS = ("/usr/lib/python3/dist-packages", "/opt/ros/noetic/lib/python3/dist-packages")
#: an environment variable naming other folders to look in (``os.pathsep``-separated)
PATH_ENV = "OSLKIT_ROS1_PYTHONPATH"


def _candidates() -> list[Path]:
    extra = [p for p in os.environ.get(PATH_ENV, "").split(os.pathsep) if p]
    return [Path(p) for p in (*extra, *SEARCH_PATHS)]


def _blocked(module: str) -> bool:
    """True where ``import module`` is switched off on purpose (``sys.modules[module] = None``)."""
    return module in sys.modules and sys.modules[module] is None


def load_rospy(by: str) -> ModuleType:
    """Import and return ``rospy`` for ``by`` (e.g. ``"platform=ros1"``).

    Raises:
        MissingDependencyError: ROS 1 is not installed (one sentence naming the apt command),
            or it is installed but fails to import.
    """
    try:
        return importlib.import_module("rospy")
    except ModuleNotFoundError as exc:
        if exc.name != "rospy":
            return _broken(by, exc)
    if not _blocked("rospy"):
        for folder in _candidates():
            if (folder / "rospy" / "__init__.py").is_file():
                if str(folder) not in sys.path:
                    sys.path.append(str(folder))
                    log.info("ROS 1: appended %s to sys.path for rospy", folder)
                try:
                    return importlib.import_module("rospy")
                except ImportError as exc:
                    return _broken(by, exc, folder)
    raise MissingDependencyError(
        f"{by} needs ROS 1 (rospy), which is not installed: {APT_INSTALL} "
        f"(Debian bookworm; elsewhere name the folder that holds rospy in {PATH_ENV})")


def _broken(by: str, exc: ImportError, folder: Path | None = None) -> ModuleType:
    where = f" from {folder}" if folder else ""
    raise MissingDependencyError(
        f"{by} needs ROS 1 (rospy), which is installed{where} but fails to import "
        f"({type(exc).__name__}: {exc}); reinstall it: {APT_INSTALL}") from None


def load_message(type_name: str, *, by: str) -> type:
    """The ROS 1 message class for ``"package/Type"`` (``"geometry_msgs/Twist"``; the ROS 2
    spelling ``"geometry_msgs/msg/Twist"`` is accepted too)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) != 2 or not all(parts):
        raise MissingDependencyError(f"{by}: {type_name!r} is not a ROS message type; write it "
                                     f"as package/Type, e.g. geometry_msgs/Twist")
    package, name = parts
    load_rospy(by)  # puts the ROS folder on sys.path where needed
    try:
        module = importlib.import_module(f"{package}.msg")
    except ModuleNotFoundError:
        deb = "python3-" + package.replace("_", "-")
        raise MissingDependencyError(f"{by} needs the ROS message package {package}, which is "
                                     f"not installed: apt-get install {deb}") from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise MissingDependencyError(f"{by}: the ROS package {package} has no message {name!r}")
    return cls
