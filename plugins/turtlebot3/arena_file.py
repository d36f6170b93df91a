"""The real arena's layout file (``hardware/arena.yaml``), read into the run's config.

``+setup=turtlebot3`` takes the map, the source, the start poses and the geofence from the file
named by ``hardware.arena`` through the resolver ``${oslkit.arena:<path>,<key>}``, so that a lab
describes its room once, in one file, and every experiment runs there.

A relative path is looked up in the working directory, then in the oslkit checkout (where
``hardware/arena.yaml`` lies in an editable install).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from oslkit.errors import ConfigError

__all__ = ["ARENA_KEYS", "ArenaFileError", "arena_value", "load_arena", "register_resolver"]

RESOLVER = "oslkit.arena"
#: what the file must give, and what the resolver derives from it
ARENA_KEYS = ("x_min", "x_max", "y_min", "y_max", "unit_m", "source", "starts",
              "start_heading_deg", "geofence_margin_m", "environment")
_DERIVED = ("source_x", "source_y", "start_positions", "start_names")
CHECKOUT = Path(__file__).resolve().parents[2]


class ArenaFileError(ConfigError):
    """The arena file is missing or malformed (one sentence, exit 2)."""


def _find(path: str) -> Path:
    p = Path(path).expanduser()
    folders = [] if p.is_absolute() else list(dict.fromkeys([Path.cwd(), CHECKOUT]))
    for candidate in [p] if p.is_absolute() else [f / p for f in folders]:
        if candidate.is_file():
            return candidate
    where = f" (looked in {' and '.join(map(str, folders))})" if folders else ""
    raise ArenaFileError(f"hardware.arena={path}: no such file{where}; give the path of your "
                         f"arena's YAML (start from hardware/arena.yaml)")


@lru_cache(maxsize=8)
def load_arena(path: str) -> dict[str, Any]:
    """The arena file at ``path``, checked, with the derived keys (``source_x``,
    ``source_y``, ``start_positions``, ``start_names``) added."""
    found = _find(path)
    try:
        data = OmegaConf.to_container(OmegaConf.load(found))
    except Exception as exc:  # yaml errors: say which file
        raise ArenaFileError(f"hardware.arena={found}: not readable YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ArenaFileError(f"hardware.arena={found}: expected a mapping of {', '.join(ARENA_KEYS)}")
    missing = [k for k in ARENA_KEYS if k not in data]
    if missing:
        raise ArenaFileError(f"hardware.arena={found} lacks {', '.join(missing)} (see "
                             f"hardware/arena.yaml for each key)")
    starts = data["starts"]
    if not isinstance(starts, list) or not starts or not all(
            isinstance(s, dict) and len(s.get("position") or []) == 2 for s in starts):
        raise ArenaFileError(f"hardware.arena={found}: starts must be a list of "
                             f"{{name: S1, position: [x, y]}}")
    source = data["source"]
    if not isinstance(source, list) or len(source) != 2:
        raise ArenaFileError(f"hardware.arena={found}: source must be [x, y] in map units")
    return {**data, "source_x": float(source[0]), "source_y": float(source[1]),
            "start_positions": [[float(v) for v in s["position"]] for s in starts],
            "start_names": [str(s.get("name", f"S{i + 1}")) for i, s in enumerate(starts)]}


def arena_value(path: str, key: str) -> Any:
    """One value of the arena file (the resolver)."""
    if key not in ARENA_KEYS + _DERIVED:
        raise ArenaFileError(f"${{{RESOLVER}:…,{key}}}: no such arena key; keys: "
                             f"{', '.join(ARENA_KEYS + _DERIVED)}")
    return load_arena(str(path))[key]


def register_resolver() -> None:
    """Make ``${oslkit.arena:path,key}`` available to configs (once per process)."""
    if not OmegaConf.has_resolver(RESOLVER):
        OmegaConf.register_new_resolver(RESOLVER, arena_value)
