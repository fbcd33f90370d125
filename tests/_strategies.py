"""Hypothesis strategies shared by the property tests (areas and obstacles in local metres,
x = east_m, y = north_m)."""

from __future__ import annotations

import math

from hypothesis import strategies as st
from shapely.geometry import Polygon, box


def star_polygons(
    r_min_m: float, r_max_m: float, max_vertices: int = 10, centre_m: float = 20.0
) -> st.SearchStrategy[Polygon]:
    """Simple star-shaped polygons: 3..max_vertices vertices at random radii around a
    random centre within ``centre_m`` of the origin."""
    return st.builds(
        lambda n, radii, cx, cy: Polygon(
            [
                (cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n))
                for k, r in enumerate(radii[:n])
            ]
        ),
        st.integers(3, max_vertices),
        st.lists(st.floats(r_min_m, r_max_m), min_size=max_vertices, max_size=max_vertices),
        st.floats(-centre_m, centre_m),
        st.floats(-centre_m, centre_m),
    )


def box_obstacles(size_min_m: float, size_max_m: float, max_count: int):
    """Lists of axis-aligned boxes (x, y, width, height) around the origin."""
    return st.lists(
        st.tuples(
            st.floats(-30, 30),
            st.floats(-30, 30),
            st.floats(size_min_m, size_max_m),
            st.floats(size_min_m, size_max_m),
        ),
        max_size=max_count,
    ).map(lambda items: tuple(box(x, y, x + w, y + h) for x, y, w, h in items))
