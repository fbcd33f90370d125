"""Unpredictability metrics on paths whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from uavchaos.planning.baselines import WalkPlanner
from uavchaos.planning.environment import get_preset
from uavchaos.planning.planner import Planner, PlannerConfig
from uavchaos.planning.types import StopCondition
from uavchaos.planning.unpredictability import (
    analog_prediction_error,
    heading_signal,
    lyapunov_heading,
    prediction_error,
    resample,
)


def test_resample_and_heading_of_a_straight_line() -> None:
    t = np.linspace(0, 100, 1001)
    t_r, n, e = resample(t, 0.5 * t, t)
    assert np.allclose(np.diff(t_r), 1.0)
    psi = heading_signal(t, 0.5 * t, t)
    assert np.allclose(psi, np.arctan2(0.5, 1.0))


def test_straight_line_is_perfectly_predictable() -> None:
    t = np.linspace(0, 600, 6001)
    err = prediction_error(t, 0.6 * t, 0.8 * t)
    assert err.cv_m == pytest.approx(0.0, abs=1e-6)
    assert err.best_m == pytest.approx(0.0, abs=1e-6)


def test_circle_is_predicted_by_the_circle_observer_only() -> None:
    t = np.linspace(0, 1200, 12001)
    r, w = 10.0, 0.1  # 1 m/s on a 10 m circle: a 30 s window spans half a turn
    n, e = r * np.sin(w * t), r * np.cos(w * t)
    err = prediction_error(t, n, e)
    assert err.circle_m < 0.05
    assert err.cv_m > 5.0


def test_random_walk_is_hard_to_predict() -> None:
    env = get_preset("50m-0obs")
    res = WalkPlanner(env, kind="random", seed=1, stop=StopCondition(max_time_s=3000.0)).run()
    err = prediction_error(res.t_s, res.north_m, res.east_m)
    assert err.best_m > 4.0


def test_lyapunov_of_heading_regular_vs_chaotic() -> None:
    t = np.linspace(0, 3000, 30001)
    n, e = 10 * np.sin(0.1 * t), 10 * np.cos(0.1 * t)
    lam_circle = lyapunov_heading(t, n, e)
    res = Planner(
        get_preset("50m-0obs"), config=PlannerConfig(seed=2), stop=StopCondition(max_time_s=3000)
    ).run()
    lam_arnold = lyapunov_heading(res.t_s, res.north_m, res.east_m)
    assert abs(lam_circle) < 0.02
    assert lam_arnold > 0.05


def test_short_path_gives_nan() -> None:
    t = np.linspace(0, 20, 201)
    assert np.isnan(prediction_error(t, t, t).cv_m)
    assert np.isnan(lyapunov_heading(t, t, t))


# ------------------------------------------------------------ pattern-aware observer
def _lanes(n_lanes: int = 12, length_m: float = 40.0, gap_m: float = 2.0):
    """A lawnmower at 1 m/s: lanes east/west joined by short north legs."""
    pts = [(0.0, 0.0)]
    for k in range(n_lanes):
        x0, y0 = pts[-1]
        x1 = x0 + (length_m if k % 2 == 0 else -length_m)
        pts.append((x1, y0))
        pts.append((x1, y0 + gap_m))
    xy = np.array(pts)
    seg = np.hypot(*np.diff(xy, axis=0).T)
    t_knots = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, t_knots[-1], 0.1)
    return t, np.interp(t, t_knots, xy[:, 1]), np.interp(t, t_knots, xy[:, 0])


def test_the_analogue_observer_sees_through_a_sweep() -> None:
    t, n, e = _lanes()
    err = prediction_error(t, n, e, analog=True)
    assert err.analog_m < 0.5  # the turn pattern repeats: predicted
    assert err.best_m > 5.0  # the generic observers are fooled at every lane end


def test_the_analogue_observer_is_rotation_and_mirror_invariant() -> None:
    t, n, e = _lanes()
    th = 0.7
    rn, re = np.sin(th) * e + np.cos(th) * n, np.cos(th) * e - np.sin(th) * n
    assert analog_prediction_error(t, rn, re) < 0.5
    assert analog_prediction_error(t, -n, e) < 0.5


def test_the_analogue_observer_cannot_predict_a_random_walk() -> None:
    env = get_preset("50m-0obs")
    res = WalkPlanner(env, kind="random", seed=2, stop=StopCondition(max_time_s=3000.0)).run()
    assert analog_prediction_error(res.t_s, res.north_m, res.east_m) > 4.0


def test_the_analogue_observer_needs_history() -> None:
    t = np.linspace(0, 100, 1001)
    assert np.isnan(analog_prediction_error(t, 0.6 * t, 0.8 * t))  # < min_history + horizon
    assert np.isnan(prediction_error(t, 0.6 * t, 0.8 * t).analog_m)  # not asked for
