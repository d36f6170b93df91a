"""oslkit-example: a third-party oslkit plugin, installed and found like any other.

The ``oslkit_example`` entry point (see ``pyproject.toml``) names this module; oslkit registers
it with its plugin manager and calls the registration hooks below. Nothing here runs on import:
the components are registered only when oslkit asks.

* ``plume_source=gaussian``: an analytic Gaussian plume (:mod:`oslkit_example.gaussian`);
* ``policy=zigzag``: surge in the plume, zigzag outside it (:mod:`oslkit_example.zigzag`);
* ``sensor@sensors.chemical=noisy_chemical``: a slow, noisy gas sensor
  (:mod:`oslkit_example.sensors`);
* config files in the package ``oslkit_example.conf`` (package data): the experiment
  ``+experiment=gaussian_zigzag`` and the policy preset ``policy=zigzag_wide``.

The opt-in geofence (:mod:`oslkit_example.geofence`) is a second plugin of this distribution,
under its own entry point.
"""

from __future__ import annotations

from oslkit import hookimpl

from .gaussian import GaussianPlumeSource
from .sensors import NoisyChemicalSensor
from .zigzag import ZigzagPolicy

__all__ = ["GaussianPlumeSource", "NoisyChemicalSensor", "ZigzagPolicy", "__version__"]

__version__ = "0.1.0"


@hookimpl
def register_plume_sources(register) -> None:
    register("gaussian", GaussianPlumeSource)


@hookimpl
def register_policies(register) -> None:
    register("zigzag", ZigzagPolicy)


@hookimpl
def register_sensors(register) -> None:
    register("noisy_chemical", NoisyChemicalSensor)


@hookimpl
def register_config_dirs(register) -> None:
    register("pkg://oslkit_example.conf")
