"""DQN checkpoints: one file, written atomically, read with clear errors.

A checkpoint is a ``torch.save`` dict loadable with ``torch.load(weights_only=True)`` (tensors,
numbers, strings, lists and dicts only: loading one never runs code). It holds

* ``format`` (``"oslkit-dqn"``) and ``format_version`` (:data:`FORMAT_VERSION`);
* ``observation`` (an :class:`~.observation.ObservationSpec` as a dict), ``action_set`` (name
  and labels), ``network`` (obs_dim, n_actions, hidden);
* ``online``, ``target`` and ``optimizer`` state dicts;
* ``counters`` (episodes, env_steps, vector_steps, gradient_steps, epsilon, wall_s);
* ``rng`` (the trainer's and the env's numpy generator states, torch's CPU generator state);
* ``curve`` (the training curve rows so far), ``config`` (the training config) and
  ``config_hash`` (its hash without the episode budget), ``trained_on`` (the run config's
  plume source, sensors, actuator, motion and episode settings: what the network learnt on);
* ``replay`` (the replay buffer) when the trainer saves it (``save_replay``, default true).

It is written to a temporary file in the same folder, flushed and fsynced, then renamed over
the target (``os.replace``): a reader, or a run resumed after SIGKILL, sees the previous
complete checkpoint or the new complete one, never half of one.
"""

from __future__ import annotations

import io
import os
import tempfile
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from oslkit.errors import OslkitError
from oslkit.extras import require
from oslkit.types import COMPASS, ActionSet

from .observation import LAYOUTS, ObservationSpec

if TYPE_CHECKING:  # pragma: no cover
    import torch

__all__ = ["CheckpointError", "FORMAT", "FORMAT_VERSION", "check_compatible", "load_checkpoint",
           "save_checkpoint"]

FORMAT = "oslkit-dqn"
#: bump when the layout of the dict changes incompatibly
FORMAT_VERSION = 1


class CheckpointError(OslkitError):
    """A DQN checkpoint is missing, damaged or does not fit; the message names the file."""


def save_checkpoint(path: Path, payload: Mapping[str, Any]) -> None:
    """Write ``payload`` (plus the format fields) to ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch = require("torch", by="writing a DQN checkpoint", extra="dqn")
    data = {"format": FORMAT, "format_version": FORMAT_VERSION, **payload}
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(data, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_checkpoint(path: Path, *, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and check a checkpoint; every problem is a CheckpointError naming the file."""
    path = Path(path).expanduser()
    if not path.exists():
        raise CheckpointError(f"DQN checkpoint {path} does not exist; train one with "
                              f"`python -m oslkit +experiment=train_dqn` (it prints where it "
                              f"writes), or set policy.train_if_missing=true")
    if path.is_dir():
        raise CheckpointError(f"DQN checkpoint {path} is a folder; give the .pt file in it "
                              f"(checkpoint.pt, or episodes-<N>.pt)")
    raw = path.read_bytes()
    torch = require("torch", by="reading a DQN checkpoint", extra="dqn")
    try:
        data = torch.load(io.BytesIO(raw), map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, zipfile.BadZipFile, ValueError, OSError) as exc:
        why = "is empty" if not raw else "is truncated or damaged"
        raise CheckpointError(f"DQN checkpoint {path} {why} ({len(raw)} bytes; "
                              f"{_first_line(exc)}); delete it and train again, or use an "
                              f"earlier one") from None
    except Exception as exc:  # an unpickling error of a file that is not ours
        raise CheckpointError(f"DQN checkpoint {path} is not a checkpoint oslkit can read "
                              f"({_first_line(exc)})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an oslkit DQN checkpoint (no format {FORMAT!r})")
    version = data.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise CheckpointError(f"DQN checkpoint {path} has format version {version}, newer than "
                              f"this oslkit reads (≤ {FORMAT_VERSION}); upgrade oslkit to load it")
    for key in ("observation", "action_set", "network", "online"):
        if key not in data:
            raise CheckpointError(f"DQN checkpoint {path} lacks {key!r}; it is incomplete")
    layout = data["observation"].get("layout")
    if layout not in LAYOUTS:
        raise CheckpointError(f"DQN checkpoint {path} was trained on observation layout "
                              f"{layout!r}, which this oslkit does not know (known: "
                              f"{', '.join(LAYOUTS)})")
    return data


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0][:160]}" if text else type(exc).__name__


def check_compatible(data: Mapping[str, Any], path: Path, *, layout: str | None = None,
                     action_set: ActionSet = COMPASS) -> ObservationSpec:
    """The checkpoint's observation spec, after checking that it was trained with ``layout``
    (None: any) and ``action_set``, and that its network fits both."""
    spec = ObservationSpec.from_dict(data["observation"])
    if layout is not None and spec.layout != layout:
        raise CheckpointError(f"DQN checkpoint {path} was trained with observation layout "
                              f"{spec.describe()}, but {layout!r} was asked for; use a "
                              f"checkpoint trained with observation={layout} or drop the "
                              f"setting to use the checkpoint's")
    acts = data["action_set"]
    labels = tuple(acts.get("labels", ()))
    if acts.get("name") != action_set.name or labels != action_set.labels:
        raise CheckpointError(f"DQN checkpoint {path} was trained with action set "
                              f"{acts.get('name')!r} ({', '.join(labels)}), but the dqn policy "
                              f"acts in {action_set.name!r} ({', '.join(action_set.labels)})")
    net = data["network"]
    if int(net["obs_dim"]) != spec.dim or int(net["n_actions"]) != action_set.n:
        raise CheckpointError(f"DQN checkpoint {path}: its network takes {net['obs_dim']} inputs "
                              f"and gives {net['n_actions']} outputs, but observation "
                              f"{spec.describe()} and {action_set.n} actions need {spec.dim} "
                              f"and {action_set.n}")
    return spec
