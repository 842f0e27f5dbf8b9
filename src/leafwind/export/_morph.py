"""The blade's bend and curl as morph targets, for formats that animate weights only.

leafwind bends each lamina per vertex (:func:`leafwind.motion.bend_lamina`: two circular
arcs, a curl across the blade and a bend along the midrib, parameters ``(b, c)`` per leaf
and key). glTF moves a mesh's vertices only by morph targets, ``p + Σ_j w_j · D_j``, with
weights animated per node. The bend is not linear in ``(b, c)``, so the targets are the
least-squares fit of the displacement by the monomials of ``(b, c)`` up to a degree
(``b, c``; then ``b², b·c, c²``; then the cubics ...), over the parameters the scene's
leaves reach (``|b| ≤ B``, ``0 ≤ c ≤ C``: the flutter's amplitudes), the lowest degree
whose largest error over that range is within the tolerance asked (default 1 % of the
lamina's length); the weights at a key are the monomials of its ``(b, c)``. The normals
get targets of the same monomials, fitted the same way (their error is reported too).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["BendTargets", "bend_targets"]

#: Highest degree tried (14 targets at degree 4).
MAX_DEGREE = 4
#: Largest error of the fitted positions, as a fraction of the lamina's length, unless
#: the caller asks for another.
DEFAULT_ERROR = 0.01
#: Samples of each parameter over its range for the fit and its check.
_GRID = 17


def _powers(degree: int) -> list[tuple[int, int]]:
    """Exponents ``(i, j)`` of ``b^i c^j``, by degree then by falling power of ``b``."""
    return [(d - j, j) for d in range(1, degree + 1) for j in range(d + 1)]


@dataclass(frozen=True)
class BendTargets:
    """Morph targets of one lamina mesh.

    Attributes
    ----------
    degree : int
    powers : list of (int, int)
        The weight of target ``k`` is ``b ** powers[k][0] * c ** powers[k][1]``.
    positions, normals : ndarray of shape (K, V, 3)
        The targets' displacements of the vertices and of their normals.
    error : float
        Largest distance, over the vertices and the fitted range, between the morphed
        vertex and :func:`~leafwind.motion.bend_lamina`'s (the mesh's units).
    normal_error : float
        The same for the (unnormalised) morphed normals, against the bent unit normals.
    bend_max, curl_max : float
        The range fitted: ``|b| ≤ bend_max``, ``0 ≤ c ≤ curl_max``.
    """

    degree: int
    powers: list[tuple[int, int]]
    positions: NDArray[np.float64]
    normals: NDArray[np.float64]
    error: float
    normal_error: float
    bend_max: float
    curl_max: float

    @property
    def names(self) -> list[str]:
        """``bend``, ``curl``, ``bend^2``, ``bend*curl``, ... (glTF ``targetNames``)."""
        def name(i: int, j: int) -> str:
            parts = [f"{n}^{k}" if k > 1 else n for n, k in (("bend", i), ("curl", j)) if k]
            return "*".join(parts)
        return [name(i, j) for i, j in self.powers]

    def weights(self, bc: NDArray) -> NDArray[np.float64]:
        """The targets' weights ``(..., K)`` at parameters ``bc`` ``(..., 2)``."""
        b, c = bc[..., 0], bc[..., 1]
        return np.stack([b ** i * c ** j for i, j in self.powers], axis=-1)


def bend_targets(positions: NDArray, normals: NDArray, frame: tuple[float, float, float],
                 bend_max: float, curl_max: float, *,
                 max_error: float | None = None, degree: int | None = None) -> BendTargets:
    """The lowest-degree fit of the bent lamina within ``max_error`` (mesh units; default
    :data:`DEFAULT_ERROR` of the lamina's length), else the degree-:data:`MAX_DEGREE` one
    (its :attr:`~BendTargets.error` says by how much it misses; the glTF export records it
    in the mesh's ``extras``).

    ``frame``: :attr:`leafwind.geometry.LeafSpec.lamina_frame` ``(base, length, width)``;
    ``bend_max`` ≥ 0, ``curl_max`` ≥ 0: the range of the scene's leaves. ``degree``:
    that degree, whatever its error.
    """
    from leafwind.motion import bend_lamina

    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    base, length, width = frame
    tol = DEFAULT_ERROR * length if max_error is None else float(max_error)
    b = np.linspace(-bend_max, bend_max, _GRID)
    c = np.linspace(0.0, curl_max, _GRID)
    grid = np.stack(np.meshgrid(b, c, indexing="ij"), -1).reshape(-1, 2)
    bent, bent_n = bend_lamina(p, grid, base=base, length=length, width=width, normals=n)
    dp = (bent - p).reshape(len(grid), -1)                          # (G, V·3)
    dn = (bent_n - n).reshape(len(grid), -1)
    best = None
    for deg in (range(1, MAX_DEGREE + 1) if degree is None else [int(degree)]):
        powers = _powers(deg)
        feats = np.stack([grid[:, 0] ** i * grid[:, 1] ** j for i, j in powers], -1)
        coef_p, *_ = np.linalg.lstsq(feats, dp, rcond=None)
        coef_n, *_ = np.linalg.lstsq(feats, dn, rcond=None)
        err = float(np.linalg.norm((feats @ coef_p - dp).reshape(len(grid), -1, 3),
                                   axis=-1).max())
        err_n = float(np.linalg.norm((feats @ coef_n - dn).reshape(len(grid), -1, 3),
                                     axis=-1).max())
        best = BendTargets(deg, powers, coef_p.reshape(len(powers), -1, 3),
                           coef_n.reshape(len(powers), -1, 3), err, err_n,
                           float(bend_max), float(curl_max))
        if err <= tol:
            break
    assert best is not None
    return best
