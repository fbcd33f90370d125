"""Figures of the chaos analysis (matplotlib, Agg backend).

Imported only by the CLI (``uavchaos analyze``) and the bench suite (``bench systems``),
never by the library.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uavchaos.analysis.bifurcation import BifurcationResult  # noqa: E402
from uavchaos.systems import get_system  # noqa: E402

COORD_NAMES = ("x", "y", "z")


def _coord_name(i: int) -> str:
    return COORD_NAMES[i] if i < len(COORD_NAMES) else f"s{i + 1}"


def plot_bifurcation(result: BifurcationResult, path: Path | str, title: str | None = None) -> Path:
    """Scatter of the recorded points against the parameter; writes a PNG."""
    pairs = result.pairs()
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    ax.scatter(pairs[:, 0], pairs[:, 1], s=0.4, c="k", marker=".", linewidths=0, alpha=0.8)
    ax.set_xlabel(result.param)
    what = "local maxima of" if _is_flow(result) else "orbit of"
    ax.set_ylabel(f"{what} {_coord_name(result.coord)}")
    ax.set_title(title or f"{result.system}: bifurcation diagram in {result.param}")
    ax.set_xlim(float(result.values[0]), float(result.values[-1]))
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _is_flow(result: BifurcationResult) -> bool:
    return get_system(result.system).kind == "flow"


def plot_lyapunov_sweep(
    system: str,
    param: str,
    values: np.ndarray,
    exponents: np.ndarray,
    path: Path | str,
    title: str | None = None,
    marks: Sequence[tuple[float, float, str]] = (),
) -> Path:
    """Exponent(s) against the parameter: ``exponents`` (n,) or (n, k); writes a PNG.
    ``marks``: extra labelled points (x, y, label), e.g. a published value."""
    ex = np.asarray(exponents)
    if ex.ndim == 1:
        ex = ex[:, None]
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    for j in range(ex.shape[1]):
        ax.plot(values, ex[:, j], lw=1.0, label=f"lambda{j + 1}")
    for x, y, label in marks:
        ax.plot([x], [y], "r*", ms=9, label=label)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel(param)
    ax.set_ylabel("Lyapunov exponent")
    ax.set_title(title or f"{system}: Lyapunov exponents against {param}")
    if ex.shape[1] > 1 or marks:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_race(
    names: Sequence[str],
    times_s: Sequence[np.ndarray],
    limit_s: float,
    path: Path | str,
    title: str = "Time to 90 % coverage, 50 m preset",
) -> Path:
    """Box plot of the per-seed time to 90 % (runs that did not reach it drawn at the
    time limit, as crosses); writes a PNG."""
    fig, ax = plt.subplots(figsize=(8.0, 0.35 * len(names) + 1.5), dpi=120)
    data = [np.where(np.isfinite(t), t, limit_s) for t in times_s]
    ax.boxplot(data, vert=False, tick_labels=list(names), showfliers=True)
    for i, t in enumerate(times_s):
        miss = ~np.isfinite(t)
        if miss.any():
            ax.scatter(np.full(miss.sum(), limit_s), np.full(miss.sum(), i + 1), marker="x", c="r")
    ax.axvline(limit_s, color="r", lw=0.6, ls="--")
    ax.set_xlabel("time to 90 % coverage [s] (x: not reached within the limit)")
    ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
