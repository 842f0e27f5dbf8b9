"""Anti-aliased polygon coverage on a pixel grid (pure numpy), for texture alpha and IoU."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["polygon_coverage", "row_crossings"]


def row_crossings(poly: NDArray[np.float64], y: NDArray[np.float64]) -> list[NDArray]:
    """x of the polygon's edge crossings with each horizontal line y[i], sorted."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ya, yb = a[:, 1], b[:, 1]
    # Half-open rule: an edge counts when y is in [min, max), so vertices count once.
    lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
    cond = (y[:, None] >= lo[None, :]) & (y[:, None] < hi[None, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (y[:, None] - ya[None, :]) / (yb - ya)[None, :]
    x = a[None, :, 0] + t * (b[:, 0] - a[:, 0])[None, :]
    return [np.sort(x[i, cond[i]]) for i in range(len(y))]


def polygon_coverage(
    points: ArrayLike, height: int, width: int, *, subsamples: int = 4
) -> NDArray[np.float64]:
    """Fraction of each pixel inside a polygon (even-odd rule), shape (height, width).

    Parameters
    ----------
    points : array_like of shape (K, 2)
        Polygon in continuous pixel coordinates ``(x = col, y = row)``: pixel ``(r, c)``
        covers ``[c, c + 1] x [r, r + 1]``.
    height, width : int
    subsamples : int
        Horizontal lines per pixel row; coverage along each line is exact.

    Returns
    -------
    ndarray of shape (height, width), float64 in [0, 1]
    """
    poly = np.asarray(points, dtype=np.float64)
    ys = (np.arange(height * subsamples) + 0.5) / subsamples
    cov = np.zeros((height * subsamples, width))
    edges = np.arange(width + 1, dtype=np.float64)
    for i, xs in enumerate(row_crossings(poly, ys)):
        if len(xs) < 2:
            continue
        a, b = xs[0::2][:, None], xs[1::2][:, None]
        # Covered length left of each pixel edge, differenced into per-pixel coverage.
        f = np.clip(edges[None, :] - a, 0.0, None) - np.clip(edges[None, :] - b, 0.0, None)
        cov[i] = np.diff(f.sum(axis=0))
    return np.clip(cov.reshape(height, subsamples, width).mean(axis=1), 0.0, 1.0)
