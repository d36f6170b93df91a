"""Test data of the memory tests: scenarios in the paper's wording, and experiences."""

from __future__ import annotations

from oslkit.types import Experience

SCENARIO = ("Frame {frame}: the robot is at position ({x}, {y}). The odor concentration at the "
            "robot is {c:.2f}. The wind speed is 0.50 m/s and the wind blows toward 0 degrees. "
            "The plume concentration increases as you approach close to the source.")


def scenario(frame: int, x: float, y: float, c: float) -> str:
    return SCENARIO.format(frame=frame, x=x, y=y, c=c)


def make_experiences(n: int = 6) -> list[Experience]:
    out = []
    for i in range(n):
        c = [6.8, 0.02, 3.1, 0.4, 1.7, 0.0][i % 6] + 0.001 * i
        action = 0 if c > 1.0 else 1
        out.append(Experience(scenario=scenario(i, 60 + 10 * i, 11 - 7 * i, c),
                              reasoning=f"The concentration {c:.2f} is "
                                        f"{'above' if action == 0 else 'not above'} the threshold "
                                        f"1.00. Response to user:#### {action}",
                              action=action, metadata={"trial": i // 3, "step": i, "c": c}))
    return out
