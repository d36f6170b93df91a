"""``scenario``: the paper's scenario encoder — sensor readings in words.

Each robot's observation becomes one scenario description, built from a template in config
(Python ``str.format`` fields, listed below) plus, when ``hint`` is on, the domain hint "The
plume concentration increases as you approach close to the source." The hint switch and the
motion speed rule give the paper's three configurations (Adaptive-Hint, Adaptive-No Hint,
Hint Only) as config.

Template fields: ``frame`` (step k), ``time_s``, ``x``, ``y`` (map units), ``concentration``,
``concentration_norm``, ``wind_speed_mps``, ``wind_direction_deg`` (where the wind blows
toward, degrees from +x, in [0, 360)), ``heading_deg``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oslkit.interfaces import Encoder
from oslkit.types import Encoded, Observation

from .templates import check_template

DEFAULT_TEMPLATE = (
    "Frame {frame}: the robot is at position ({x:.0f}, {y:.0f}). The odor concentration at the "
    "robot is {concentration:.2f}. The wind speed is {wind_speed_mps:.2f} m/s and the wind "
    "blows toward {wind_direction_deg:.0f} degrees.")
DEFAULT_HINT = "The plume concentration increases as you approach close to the source."
NO_WIND = "no wind reading"


@dataclass
class ScenarioConfig:
    #: the scenario description (str.format fields: see the module docs)
    template: str = DEFAULT_TEMPLATE
    #: append the domain hint (the paper's "Hint" configurations)
    hint: bool = True
    hint_text: str = DEFAULT_HINT

    def __post_init__(self) -> None:
        check_template("template", self.template, _example_fields())


def _example_fields() -> dict[str, float]:
    return {"frame": 0, "time_s": 0.0, "x": 1.0, "y": 1.0, "concentration": 1.0,
            "concentration_norm": 0.1, "wind_speed_mps": 0.5, "wind_direction_deg": 0.0,
            "heading_deg": 180.0}


class ScenarioEncoder(Encoder):
    """One scenario text per robot (``Encoded.texts``), and the numbers it was made from
    (``Encoded.features``: x, y, concentration, wind_u, wind_v) for memories that want them."""

    Config = ScenarioConfig

    def encode(self, obs: Observation) -> Encoded:
        direction = (np.degrees(obs.wind_direction_rad) + 360.0) % 360.0
        speed = obs.wind_speed_mps
        heading = (np.degrees(obs.heading_rad) + 360.0) % 360.0
        suffix = (" " + self.config.hint_text) if self.config.hint else ""
        texts = []
        for b in range(obs.batch_size):  # string formatting is per robot by nature
            fields = {"frame": obs.step, "time_s": obs.time_s, "x": obs.position[b, 0],
                      "y": obs.position[b, 1], "concentration": obs.concentration[b],
                      "concentration_norm": obs.concentration_norm[b],
                      "wind_speed_mps": speed[b], "wind_direction_deg": direction[b],
                      "heading_deg": heading[b]}
            text = self.config.template.format_map(fields)
            if np.isnan(direction[b]):
                text = text.replace("nan", NO_WIND, 1)
            texts.append(text + suffix)
        features = np.stack([obs.position[:, 0], obs.position[:, 1], obs.concentration,
                             obs.wind_u, obs.wind_v], axis=1)
        return Encoded(texts=texts, features=features)
