"""The kinds table: every kind of pluggable component, declared once.

One row per kind gives its name (the config group, the ``cfg`` key, the registration hook's
suffix and, by convention, the interface's name all share it), its interface, its role in a
run, the option the default run chooses, and the name of its contract check in
:mod:`oslkit.testing`. Everything else is derived from it:

* the registrable kinds and their hooks (:mod:`oslkit.registry`: ``register_<plural>``);
* the Hydra schemas (:func:`oslkit.config.store_configs`) and the component slots of a run
  (:func:`slots`);
* the build order of a session (:func:`build_order`: the table's order, moved so that a
  component comes after every slot its class ``requires``);
* the pipeline (:class:`oslkit.loop.Pipeline`) and the contract-check dispatch
  (:func:`oslkit.testing.check_component`).

Adding a kind is one row here, its interface, and its registration hookspec.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

from .interfaces import (Actuator, Component, Encoder, LLMBackend, Platform, Policy, PlumeSource,
                         Retriever, Sensor, World)
from .tasks import Task

__all__ = ["KINDS", "Kind", "Role", "build_order", "kind", "plural", "slots"]


class Role:
    """What a kind does in a run."""

    #: the simulated field that simulated sensors read
    FIELD = "field"
    #: what judges an episode and draws a map
    WORLD = "world"
    #: owns a run's connection and clock
    SERVICE = "service"
    #: a stage of the sense → encode → retrieve → decide → act step
    STAGE = "stage"
    #: what a Hydra run does with its composed config
    TASK = "task"


@dataclass(frozen=True)
class Kind:
    """One kind of component.

    Attributes:
        name: the config group, the ``cfg`` key and the registration hook's suffix.
        interface: the base class every registered component of the kind derives from.
        role: one of :class:`Role`.
        default: the option the default run (``conf/config.yaml``) chooses.
        many: several components of the kind per run, each in a slot ``<name>s.<key>``
            (sensors: ``sensors.chemical``, ``sensors.anemometer``).
        check: the contract check in :mod:`oslkit.testing`, by name (None: none).
        summary: one line for listings.
    """

    name: str
    interface: type
    role: str
    default: str
    many: bool = False
    check: str | None = None
    summary: str = ""

    @property
    def plural(self) -> str:
        return plural(self.name)

    @property
    def hook(self) -> str:
        """The registration hookspec: ``register_policies``."""
        return f"register_{self.plural}"

    @property
    def slot(self) -> str:
        """The config key: the name, or for ``many`` kinds the mapping ``<plural>``."""
        return self.plural if self.many else self.name


def plural(name: str) -> str:
    """``policy`` → ``policies``, ``sensor`` → ``sensors``."""
    return name[:-1] + "ies" if name.endswith("y") else name + "s"


#: The table. Its order is the build order where ``requires`` does not say otherwise: the
#: field, the world judged on it, the platform, then the stages (sensors and actuator before
#: the policy, so a policy can ask the motion model where a move lands).
KINDS: tuple[Kind, ...] = (
    Kind("plume_source", PlumeSource, Role.FIELD, "windtunnel", check="check_plume_source",
         summary="the simulated concentration and wind field"),
    Kind("world", World, Role.WORLD, "plume", check="check_world",
         summary="the search area, true source and units an episode is judged on"),
    Kind("platform", Platform, Role.SERVICE, "sim", check="check_platform",
         summary="the connection and clock of a run"),
    Kind("sensor", Sensor, Role.STAGE, "chemical", many=True, check="check_sensor",
         summary="reads channels (concentration, wind, …) for a batch of robots"),
    Kind("actuator", Actuator, Role.STAGE, "kinematic", check="check_actuator",
         summary="moves the robots"),
    Kind("llm_backend", LLMBackend, Role.STAGE, "none", check="check_llm_backend",
         summary="a chat-completion service"),
    Kind("encoder", Encoder, Role.STAGE, "none", check="check_encoder",
         summary="turns observations into texts or features"),
    Kind("retriever", Retriever, Role.STAGE, "none", check="check_retriever",
         summary="a memory of experiences"),
    Kind("policy", Policy, Role.STAGE, "moth", check="check_policy",
         summary="chooses an action per robot"),
    Kind("task", Task, Role.TASK, "evaluate", summary="what a run does"),
)

_BY_NAME: Mapping[str, Kind] = {k.name: k for k in KINDS}


def kind(name: str) -> Kind:
    """The row of kind ``name`` (KeyError naming the kinds if there is none)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown kind {name!r}; kinds are {', '.join(_BY_NAME)}") from None


def component_kinds() -> tuple[Kind, ...]:
    """The kinds of pipeline components (everything but tasks)."""
    return tuple(k for k in KINDS if k.role != Role.TASK)


def slots(sensor_keys: Iterable[str] = ()) -> list[tuple[str, Kind]]:
    """(slot, kind) of every component of a run, in table order: one slot per single kind, one
    per key of a ``many`` kind (``sensors.chemical``)."""
    out: list[tuple[str, Kind]] = []
    keys = list(sensor_keys)
    for k in component_kinds():
        if k.many:
            out += [(f"{k.slot}.{key}", k) for key in keys]
        else:
            out.append((k.name, k))
    return out


def build_order(slot_kinds: Sequence[tuple[str, Kind]],
                requires: Mapping[str, Sequence[str]]) -> list[str]:
    """The slots in an order that builds every slot after the slots it requires.

    ``requires`` maps a slot to the slots (or kind names of ``many`` kinds, e.g. ``sensor``)
    its chosen class needs. The table's order is kept wherever the requirements allow (a
    stable topological sort); a cycle is reported naming its slots.
    """
    order = [slot for slot, _ in slot_kinds]
    kind_of = {slot: k.name for slot, k in slot_kinds}
    placed: list[str] = []
    visiting: set[str] = set()

    def needs(slot: str) -> list[str]:
        out = []
        for name in requires.get(slot, ()):
            out += [s for s in order if s == name or kind_of[s] == name and s != slot]
        return out

    def place(slot: str, path: tuple[str, ...]) -> None:
        if slot in placed:
            return
        if slot in visiting:
            raise ValueError(f"components require each other in a cycle: "
                             f"{' → '.join(path + (slot,))}")
        visiting.add(slot)
        for dep in needs(slot):
            place(dep, path + (slot,))
        visiting.discard(slot)
        placed.append(slot)

    for slot in order:
        place(slot, ())
    return placed


def is_component(cls: type) -> bool:
    return isinstance(cls, type) and issubclass(cls, Component)
