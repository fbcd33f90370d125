"""Trajectory figures for the hybrid planner's reports (matplotlib, Agg backend).

:func:`plot_trajectory_panels` draws several plans side by side in the spirit of the
thesis' Figs. 6.1, 7.1 and 7.2: the path (flow samples in one colour, transit lines in
another), the obstacles in black and the zone goals the transit reached as red dots.
Kept outside :mod:`uavchaos.planning` so the library stays free of I/O and plotting.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavchaos.planning.environment import Environment


@dataclass
class Panel:
    """One subplot: a plan's samples (x = east_m, y = north_m) and labels."""

    env: Environment
    east_m: np.ndarray
    north_m: np.ndarray
    title: str
    phase: np.ndarray | None = None
    goals_xy: Sequence[tuple[float, float]] = field(default_factory=list)


def plot_trajectory_panels(panels: Sequence[Panel], path: str | Path, ncols: int = 2) -> Path:
    # in-function: matplotlib is the optional "plot" extra (and ~0.5 s to import)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as MplPolygon

    n = len(panels)
    ncols = min(ncols, n)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 4.2 * nrows), squeeze=False)
    for ax, p in zip(axes.ravel(), panels, strict=False):
        ex, ny = p.env.area.exterior.xy
        ax.plot(ex, ny, color="0.3", lw=1.0)
        for obs in p.env.obstacles:
            ax.add_patch(MplPolygon(np.asarray(obs.exterior.coords), color="black"))
        if p.phase is not None and (p.phase == "transit").any():
            flow = p.phase != "transit"
            ax.plot(
                np.where(flow, p.east_m, np.nan), np.where(flow, p.north_m, np.nan),
                lw=0.3, color="tab:blue", label="flow",
            )  # fmt: skip
            ax.plot(
                np.where(~flow, p.east_m, np.nan), np.where(~flow, p.north_m, np.nan),
                lw=0.4, color="tab:orange", label="chaotic transit",
            )  # fmt: skip
            ax.legend(loc="upper right", fontsize=6)
        else:
            ax.plot(p.east_m, p.north_m, lw=0.3, color="tab:blue")
        if len(p.goals_xy):
            g = np.asarray(p.goals_xy)
            ax.plot(g[:, 0], g[:, 1], "o", color="red", ms=3)
        ax.set_title(p.title, fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)", fontsize=7)
        ax.set_ylabel("north (m)", fontsize=7)
        ax.tick_params(labelsize=6)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out
