"""Outlines the geometry tests share, built from their own formulas."""

from __future__ import annotations

import numpy as np
import pytest


def polar_outline(r_of_theta, n: int, scale: float = 0.05) -> np.ndarray:
    """A star-shaped outline r(θ) around (0, scale), counter-clockwise, n points."""
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    r = r_of_theta(th)
    return np.column_stack([scale * r * np.cos(th), scale * (1.0 + r * np.sin(th))])


OUTLINES = {
    "convex": polar_outline(lambda t: np.ones_like(t), 40),
    "concave": polar_outline(lambda t: 0.6 + 0.4 * np.cos(3 * t) ** 2, 90),
    "lobed": polar_outline(lambda t: 1.0 + 0.45 * np.cos(5 * t), 300),
    # A finely serrated margin: 2,000 points, a tooth every 8 points.
    "serrated": polar_outline(
        lambda t: (0.8 + 0.2 * np.sin(t)) * (1.0 + 0.03 * (np.arange(t.size) % 8 == 0)), 2000
    ),
}


@pytest.fixture(params=sorted(OUTLINES))
def named_outline(request) -> tuple[str, np.ndarray]:
    return request.param, OUTLINES[request.param]


def point_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule, vectorised; ``points`` (N, 2), ``poly`` (K, 2)."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = poly, np.roll(poly, -1, axis=0)
    cond = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.count_nonzero(cond & (x < xint), axis=1) % 2) == 1
