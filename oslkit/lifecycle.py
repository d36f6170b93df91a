"""A run's lifecycle, written once: what every way of driving robots goes through.

An evaluation run (:meth:`oslkit.session.Session.run_trials`) and the reinforcement-learning
environment (:class:`oslkit_plugins.dqn.env.VectorOSLEnv`, and so Gymnasium's ``make_vec``)
both open a :class:`RunLifecycle` from their session (:meth:`Session.run_lifecycle`). Between
:meth:`~RunLifecycle.start` and :meth:`~RunLifecycle.end`:

* the core geofence (``episode.geofence_margin_m``, :class:`oslkit.safety.Geofence`) vetoes
  commands;
* the components that implement hooks (a Bayesian policy drawing its belief at
  ``on_episode_end``) observe the run;
* every plugin's ``on_run_start`` has been called, so a monitor that arms itself there (one that
  looks for its sensor among ``run.components``, as the example plugin's speed clamp does) is
  armed; ``on_run_end`` disarms it.

So a safety monitor acts on the robots whichever of the two drives them: a policy trained
through the environment on ``+setup=turtlebot3`` is fenced exactly as an evaluation run is.
"""

from __future__ import annotations

import logging
from typing import Any, Sequence

from .records import RunInfo, TrialResult

__all__ = ["RunLifecycle"]

log = logging.getLogger(__name__)


class RunLifecycle:
    """Registers a run's monitors and observers, and calls ``on_run_start`` / ``on_run_end``.

    Args:
        pm: the session's plugin manager.
        info: the run as observers see it (``on_run_start``'s argument).
        observers: plugin objects registered for the run only (the geofence, observing
            components, a result collector); one registered already is left alone, and is not
            unregistered at the end.

    Use :meth:`attach` (register), :meth:`start` (``on_run_start``) and :meth:`end`
    (``on_run_end``, then unregister). :meth:`end` is safe to call once whatever happened
    before; later calls do nothing.
    """

    def __init__(self, pm: Any, info: RunInfo, observers: Sequence[object] = ()) -> None:
        self.pm, self.info = pm, info
        self.observers = list(observers)
        self._attached: list[object] = []
        self.ended = False

    def attach(self) -> None:
        """Register the run's observers (before the platform connects)."""
        for observer in self.observers:
            if observer not in self._attached and not self.pm.is_registered(observer):
                self.pm.register(observer)
                self._attached.append(observer)

    def start(self) -> None:
        """Attach (if not yet) and call ``on_run_start``: every monitor arms itself."""
        self.attach()
        self.pm.hook.on_run_start(run=self.info)

    def end(self, results: Sequence[TrialResult] = (), interrupted: bool = False) -> None:
        """Call ``on_run_end`` (monitors disarm, recorders close), then unregister what
        :meth:`attach` registered, even when an observer's ``on_run_end`` raised."""
        if self.ended:
            return
        self.ended = True
        try:
            self.pm.hook.on_run_end(run=self.info, results=list(results),
                                    interrupted=interrupted)
        finally:
            for observer in reversed(self._attached):
                self.pm.unregister(observer)
            self._attached.clear()

    def __enter__(self) -> "RunLifecycle":
        self.start()
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        self.end(interrupted=exc_type is not None)
