"""Where the petiole goes when the lamina moves.

The petiole's base is fixed to the twig at the leaf frame's origin; its lamina end is where
the lamina's local transform carries the attachment point ``(0, 0, petiole_length)``, with
the lamina's +Z as its end tangent. Two models join the two ends:

- ``"straight"`` (the default): a straight petiole from the fixed base to the moving end,
  one transform per leaf per frame (a rotation and a stretch along its axis). It is the
  paper's model (petiole and lamina move as one) made to keep the base on the twig when the
  displacements SX, SY are not zero, and it costs nothing per vertex, so canopies of 10^6
  leaves can use instancing and glTF nodes.
- ``"bent"``: a tube swept from the base (tangent +Z) to the end (the lamina's +Z), built
  by :mod:`leafwind.geometry` per frame: rounder, costlier.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._validate import check_real
from leafwind.errors import MotionError

__all__ = ["PETIOLE_MODES", "mat_petiole_straight", "petiole_end"]

PETIOLE_MODES = ("straight", "bent")


def petiole_end(local: ArrayLike, petiole_length: float) -> tuple[NDArray, NDArray]:
    """Position and unit tangent of the petiole's lamina end, in the leaf frame.

    Parameters
    ----------
    local : array_like of shape (..., 4, 4)
        Leaf local transforms.
    petiole_length : float
        Metres.

    Returns
    -------
    end : ndarray of shape (..., 3)
    tangent : ndarray of shape (..., 3)
        The lamina's +Z axis (the petiole's direction where it meets the lamina).
    """
    ell = check_real("petiole_length", petiole_length, lo=0.0, lo_open=True, error=MotionError)
    m = np.asarray(local, dtype=np.float64)
    tangent = m[..., :3, 2]
    return m[..., :3, 3] + ell * tangent, tangent.copy()


def mat_petiole_straight(local: ArrayLike, petiole_length: float) -> NDArray[np.float64]:
    """Transforms of a straight petiole (modelled from z = 0 to z = ``petiole_length``).

    The result maps the rest petiole's base to the origin (fixed to the twig) and its end
    to :func:`petiole_end`; its X axis is the lamina's X made perpendicular to the petiole,
    so the petiole turns with the lamina. It stretches along its axis by
    ``|end| / petiole_length`` (within a few per cent for millimetre displacements), so it
    is not rigid.

    Parameters
    ----------
    local : array_like of shape (..., 4, 4)
    petiole_length : float

    Returns
    -------
    ndarray of shape (..., 4, 4)
    """
    end, _ = petiole_end(local, petiole_length)
    m = np.asarray(local, dtype=np.float64)
    length = np.linalg.norm(end, axis=-1, keepdims=True)
    z = end / length
    x = m[..., :3, 0] - np.sum(m[..., :3, 0] * z, axis=-1, keepdims=True) * z
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    out = np.zeros(m.shape)
    out[..., :3, 0] = x
    out[..., :3, 1] = y
    out[..., :3, 2] = z * (length / float(petiole_length))
    out[..., 3, 3] = 1.0
    return out
