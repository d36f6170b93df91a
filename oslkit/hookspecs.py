"""Plugin hook specifications (pluggy).

There are three sorts of hook, and the pipeline stages are none of them: a stage runs exactly
one configured component, so :mod:`oslkit.loop` calls it as a plain method.

* **Registration** (one per kind, plus tasks and commands): called once when the plugin manager
  is built. Each receives a typed ``register`` callable; call it once per component you provide::

      @oslkit.hookimpl
      def register_policies(register):
          register("zigzag", ZigzagPolicy)

  The host checks that the class implements the kind's interface, rejects a name that another
  plugin already registered (naming both), and lists what is installed when a config asks for a
  name nobody registered.
* **Observers** (``on_*``): every implementation is called; return values are ignored. Use them
  for recorders, loggers and progress displays. Arrays are shared with the loop: do not modify.
* **Veto** (``override_command``): first non-None result wins; a safety monitor (geofence,
  e-stop, speed clamp) returns a replacement command.

Units: positions in map units (see :class:`oslkit.types.SearchArea`), speeds m/s, angles rad.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Sequence

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from .records import RunInfo, TrialResult
    from .types import Command, Decision, Observation, RobotState

PROJECT = "oslkit"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: ``register(name, cls)``: the callable every registration hook receives.
Register = Callable[[str, type], None]


# --------------------------------------------------------------------------- registration
@hookspec
def register_plume_sources(register: Register) -> None:
    """Register :class:`oslkit.interfaces.PlumeSource` classes (config group ``plume_source``):
    simulated concentration and wind fields that simulated sensors read."""


@hookspec
def register_worlds(register: Register) -> None:
    """Register :class:`oslkit.interfaces.World` classes (config group ``world``): what judges
    an episode (search area, true source, units) and draws its map."""


@hookspec
def register_platforms(register: Register) -> None:
    """Register :class:`oslkit.interfaces.Platform` classes (config group ``platform``): the
    connection and the clock of a run (``sim``; a robot platform)."""


@hookspec
def register_sensors(register: Register) -> None:
    """Register :class:`oslkit.interfaces.Sensor` classes (config group ``sensor``, placed in
    a slot of ``sensors``: ``sensor@sensors.chemical=<name>``)."""


@hookspec
def register_encoders(register: Register) -> None:
    """Register :class:`oslkit.interfaces.Encoder` classes (config group ``encoder``): they
    turn a step's observations into scenario texts or features for retrievers and policies."""


@hookspec
def register_retrievers(register: Register) -> None:
    """Register :class:`oslkit.interfaces.Retriever` classes (config group ``retriever``):
    memories of experiences, queried for the top-k most similar to each scenario."""


@hookspec
def register_llm_backends(register: Register) -> None:
    """Register :class:`oslkit.interfaces.LLMBackend` classes (config group ``llm_backend``):
    chat-completion services that answer a batch of requests concurrently."""


@hookspec
def register_policies(register: Register) -> None:
    """Register :class:`oslkit.interfaces.Policy` classes (config group ``policy``): they
    choose an action per robot from its observation, encoding and retrieved experiences."""


@hookspec
def register_actuators(register: Register) -> None:
    """Register :class:`oslkit.interfaces.Actuator` classes (config group ``actuator``): they
    execute each step's commands, in simulation or on a robot."""


@hookspec
def register_tasks(register: Register) -> None:
    """Register run tasks, selected by ``task=<name>``: classes derived from
    :class:`oslkit.tasks.Task` (``evaluate`` runs trials; later: training, memory building)."""


@hookspec
def register_commands(register: Callable[[str, Callable[[list[str]], int], str], None]) -> None:
    """Register command-line subcommands: ``register(name, main, help)``, where ``main(argv)``
    returns an exit status. ``python -m oslkit <name> …`` calls it instead of a Hydra run."""


@hookspec
def register_config_dirs(register: Callable[[Any], None]) -> None:
    """Register folders of Hydra config files (experiments, option presets) that ship with the
    plugin's distribution: ``register("pkg://my_dist.conf")`` (a package with an
    ``__init__.py``, installed as package data; preferred) or ``register(path)`` (an absolute
    folder). A file ``experiment/fast.yaml`` in it is then ``+experiment=fast``, and
    ``policy/wide.yaml`` is ``policy=wide``.

    oslkit's own ``oslkit.conf`` is searched first, then the plugins' folders by plugin name.
    A folder that does not exist, or a config name that oslkit or another plugin already
    provides, is a startup error naming both.
    """


# --------------------------------------------------------------------------- observers
@hookspec
def on_run_start(run: "RunInfo") -> None:
    """Called once, after every component is built and before the first episode.

    Args:
        run: the resolved config, output folder, built components and number of trials.
    """


@hookspec
def on_episode_start(trial_ids: Sequence[int], state: "RobotState") -> None:
    """Called when a batch of episodes starts, with the start poses.

    Args:
        trial_ids: the trial number of each robot in the batch (robot b runs trial_ids[b]).
        state: start positions (B, 2) in map units and headings (B,) in radians.
    """


@hookspec
def on_step_start(step: int, state: "RobotState", agent_ids: Any) -> None:
    """Called at the start of each lockstep step, before sensing.

    Args:
        step: lockstep step index k (time = k · dt_s).
        state: poses of the whole batch; ``agent_ids`` (B_active,) are the robots still searching.
    """


@hookspec
def on_step_end(step: int, observation: "Observation", decision: "Decision",
                command: "Command", state: "RobotState") -> None:
    """Called after the actuator moved the robots at step ``step``.

    Args:
        observation: what the active robots sensed (``observation.agent_ids``).
        decision: the policy's actions and per-decision info for those robots.
        command: the heading (rad) and speed (m/s) executed, after any override.
        state: the poses of the whole batch after the move.
    """


@hookspec
def on_episode_end(results: Sequence["TrialResult"]) -> None:
    """Called at the step on which episodes end, with one TrialResult per ended episode
    (outcome, steps, distance, trajectory). Recorders write each trial to disk here, so an
    interrupted run keeps every finished trial."""


@hookspec
def on_run_end(run: "RunInfo", results: Sequence["TrialResult"], interrupted: bool) -> None:
    """Called once at the end of a run, also when it was interrupted (Ctrl-C, or a component
    that stopped it with an error), with the trials that finished."""


# --------------------------------------------------------------------------- veto
@hookspec(firstresult=True)
def override_command(observation: "Observation", command: "Command") -> "Command | None":
    """Replace a step's command before the actuator executes it (geofence, e-stop, clamp).

    Args:
        observation: what the active robots sensed this step (positions in map units).
        command: the proposed heading (B,) in rad and speed (B,) in m/s.

    Returns:
        A replacement :class:`oslkit.types.Command` of the same batch size, or None to let the
        command through. The first plugin that returns a command wins.
    """
