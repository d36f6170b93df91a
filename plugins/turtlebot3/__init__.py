"""The paper's robot in one room: a Turtlebot3 with an MQ-3 gas sensor and a Gill WindSonic.

Its simulated models live here — the ``unicycle`` actuator (a heading controller turning at
≤ 0.3 rad/s, arcs integrated in sub-steps) and the ``mq3`` and ``windsonic`` sensor models (ADC,
baseline, response lag, noise, calm threshold, apparent wind) — next to what talks to the real
devices, so the simulated and the real robot share their maths:

* :mod:`.unicycle`: the actuator model and its heading controller;
* :mod:`.sensor_models`: the simulated MQ-3 and WindSonic.

The arena it drives in is ``+setup=arena`` (``conf/setup/arena.yaml``, docs/arena.md).
"""

from __future__ import annotations

from oslkit import hookimpl

from .sensor_models import MQ3Sensor, WindSonicAnemometer
from .unicycle import UnicycleActuator

__all__ = ["MQ3Sensor", "UnicycleActuator", "WindSonicAnemometer"]


@hookimpl
def register_actuators(register):
    register("unicycle", UnicycleActuator)


@hookimpl
def register_sensors(register):
    register("mq3", MQ3Sensor)
    register("windsonic", WindSonicAnemometer)
