"""The WindSonic's reading as a vector in its own frame, and back: what the ROS topic carries.

The robot-side node publishes each frame as a ``geometry_msgs/Vector3Stamped`` in the sensor's
frame, following ROS's REP 103: ``x`` toward the North mark, ``y`` 90° counter-clockwise from it
(seen from above: to the mark's left), ``z`` up (always 0: the WindSonic is a 2-D instrument).
The vector is the air's velocity (where it blows *toward*, m/s). The instrument reports where
the wind comes *from*, clockwise from the mark, so for speed ``s`` and direction ``d``::

    x = -s cos(d)        y = s sin(d)

A frame whose direction is blank (below the instrument's 0.05 m/s threshold) has no direction:
``x`` and ``y`` are NaN. The PC-side ``windsonic_ros`` turns the vector back with
:func:`reading_from_vector` and then uses the same maths as ``windsonic_serial``.

Standard library only, Python ≥ 3.8 (shared with the robot-side node).
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

__all__ = ["reading_from_vector", "vector_from_reading"]


def vector_from_reading(speed_mps: float, direction_deg: Optional[float]) -> Tuple[float, float]:
    """(x, y) of the air's velocity in the sensor frame (m/s); (NaN, NaN) without a direction."""
    if direction_deg is None:
        return math.nan, math.nan
    rad = math.radians(direction_deg)
    return -speed_mps * math.cos(rad), speed_mps * math.sin(rad)


def reading_from_vector(x: float, y: float) -> Tuple[float, Optional[float]]:
    """(speed in m/s, direction the wind comes from in degrees clockwise from the North mark,
    in [0, 360)) from the sensor-frame vector; (NaN, None) for a vector without a direction."""
    if math.isnan(x) or math.isnan(y):
        return math.nan, None
    direction = math.degrees(math.atan2(y, -x)) % 360.0
    return math.hypot(x, y), direction
