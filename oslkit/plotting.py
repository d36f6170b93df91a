"""Trajectory plots over the concentration map (like the paper's Fig. 13)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402

from .interfaces import World  # noqa: E402
from .records import TrialResult  # noqa: E402
from .types import Outcome  # noqa: E402

__all__ = ["plot_trajectories"]

OUTCOME_STYLE = {
    Outcome.SUCCESS: ("tab:green", "success"),
    Outcome.TIMEOUT: ("tab:orange", "timeout"),
    Outcome.OUT_OF_BOUNDS: ("tab:red", "out of bounds"),
}


def plot_trajectories(world: World, results: Sequence[TrialResult], path: Path, *,
                      title: str = "", success_radius_units: float | None = None,
                      max_trials: int = 30) -> Path:
    """Save a PNG: the world's background (the time-averaged concentration map of a simulated
    plume; none for a real arena), the source, and up to ``max_trials`` trajectories coloured
    by outcome (start ○, end ×)."""
    area = world.area
    fig, ax = plt.subplots(figsize=(7.5, 7.5 * (area.y_max - area.y_min) / (area.x_max - area.x_min) + 0.6))
    background = world.background()
    if background is not None:
        x, y, conc = background
        im = ax.imshow(conc, origin="lower", extent=(x[0], x[-1], y[0], y[-1]), cmap="Blues",
                       aspect="equal", interpolation="nearest")
        fig.colorbar(im, ax=ax, shrink=0.8, label="mean concentration")
    seen: set[Outcome] = set()
    for r in results[:max_trials]:
        color, label = OUTCOME_STYLE.get(r.outcome, ("gray", r.outcome.value))
        ax.plot(r.trajectory[:, 0], r.trajectory[:, 1], color=color, lw=1.0, alpha=0.8,
                label=None if r.outcome in seen else label)
        seen.add(r.outcome)
        ax.plot(*r.start, "o", ms=4, mfc="white", mec=color)
        ax.plot(*r.final, "x", ms=5, color=color)
    ax.plot(area.source_x, area.source_y, "*", ms=14, color="gold", mec="black", label="source")
    if success_radius_units:
        ax.add_patch(plt.Circle((area.source_x, area.source_y), success_radius_units, fill=False,
                                ls="--", color="black", lw=0.8))
    ax.set_xlim(area.x_min, area.x_max)
    ax.set_ylim(area.y_min, area.y_max)
    ax.set_xlabel(f"x (map units, 1 = {area.unit_m:g} m)")
    ax.set_ylabel("y (map units)")
    shown = min(len(results), max_trials)
    ax.set_title(f"{title} — {shown} of {len(results)} trials".strip(" —"))
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
