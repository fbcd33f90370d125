"""The zones of map zoning and the destinations they offer (:class:`Candidate`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from uavchaos.planning.techniques.contract import PlannerView


@dataclass
class Candidate:
    """A possible destination: a zone (or region) with its goal point and ranking keys."""

    zone: int
    goal_xy: tuple[float, float]  # x = east_m, y = north_m; always in the free region
    density: float
    distance_m: float
    visible: bool = False
    score: float = 0.0


class Zones:
    """``n_north x n_east`` rectangular zones over the area's bounding box, with the
    free cells of the coverage grid assigned by their centres."""

    def __init__(self, planner: PlannerView, zones: tuple[int, int]) -> None:
        grid = planner.grid
        self.n_north, self.n_east = zones
        minx, miny, maxx, maxy = planner.env.area.bounds
        self.bounds = (minx, miny, maxx, maxy)
        north, east = grid.cell_centres_ne()
        zi = np.clip(((east - minx) / (maxx - minx) * self.n_east).astype(int), 0, self.n_east - 1)
        zj = np.clip(
            ((north - miny) / (maxy - miny) * self.n_north).astype(int), 0, self.n_north - 1
        )
        self.cell_zone = (zj * self.n_east + zi).ravel()
        self.n = self.n_north * self.n_east
        free = grid.free.ravel()
        self.free_per_zone = np.bincount(self.cell_zone[free], minlength=self.n)
        self.cell_x = east.ravel()
        self.cell_y = north.ravel()
        w = (maxx - minx) / self.n_east
        h = (maxy - miny) / self.n_north
        k = np.arange(self.n)
        self.mid_x = minx + (k % self.n_east + 0.5) * w
        self.mid_y = miny + (k // self.n_east + 0.5) * h
        fs = planner.free_space
        self.mid_free = shapely.contains_xy(fs.geometry, self.mid_x, self.mid_y)

    def zone_of(self, x: float, y: float) -> int:
        minx, miny, maxx, maxy = self.bounds
        zi = min(max(int((x - minx) / (maxx - minx) * self.n_east), 0), self.n_east - 1)
        zj = min(max(int((y - miny) / (maxy - miny) * self.n_north), 0), self.n_north - 1)
        return zj * self.n_east + zi

    def densities(self, grid: Any) -> np.ndarray:
        cov = grid.covered.ravel() & grid.free.ravel()
        covered = np.bincount(self.cell_zone[cov], minlength=self.n)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.free_per_zone > 0, covered / self.free_per_zone, np.inf)
