"""Where branches and leaves sit at rest: a single leaf, a twig, a procedural canopy.

A :class:`Layout` is pure geometry at rest, in world coordinates: branch frames (origin at
the base, +Z along the branch), leaf frames (origin at the petiole base on its twig, +Z
along the petiole, +Y the lamina normal) and per-leaf sizes. It knows no wind and no
noise; :func:`leafwind.motion.build_rig` turns it into a :class:`~leafwind.motion.Rig`.

Every per-leaf variation (size, orientation) is drawn from the seed in leaf order, never
from a leaf's position, so neighbours do not vary in step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._rng import RngLike, as_generator
from leafwind._validate import check_int, check_real
from leafwind.errors import MotionError

__all__ = ["LAYOUTS", "Layout", "canopy", "mat_frame", "single_leaf", "twig"]

LAYOUTS = ("single", "twig", "canopy")
UP = np.array([0.0, 1.0, 0.0])


def _unit(v: NDArray) -> NDArray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def mat_frame(origin: ArrayLike, z_axis: ArrayLike, up: ArrayLike = UP) -> NDArray[np.float64]:
    """Frames with +Z along ``z_axis`` and +Y as close to ``up`` as possible.

    Parameters
    ----------
    origin, z_axis, up : array_like of shape (..., 3)
        Broadcast together. Where ``up`` is parallel to ``z_axis``, world +X or +Z is used
        as the hint instead.

    Returns
    -------
    ndarray of shape (..., 4, 4)
        Rigid transforms (X = Y × Z, right-handed).
    """
    o, z, u = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (origin, z_axis, up)))
    z = _unit(z)
    y = u - np.sum(u * z, -1, keepdims=True) * z
    bad = np.linalg.norm(y, axis=-1) < 1e-9
    if np.any(bad):
        alt = np.where(np.abs(z[bad, 0:1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        y[bad] = alt - np.sum(alt * z[bad], -1, keepdims=True) * z[bad]
    y = _unit(y)
    x = np.cross(y, z)
    m = np.zeros((*o.shape[:-1], 4, 4))
    m[..., :3, 0], m[..., :3, 1], m[..., :3, 2], m[..., :3, 3] = x, y, z, o
    m[..., 3, 3] = 1.0
    return m


def _rotate(v: NDArray, axis: NDArray, angle: NDArray) -> NDArray:
    # Rodrigues on vectors (..., 3) about unit axes (..., 3).
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    return v * c + np.cross(axis, v) * s + axis * np.sum(axis * v, -1, keepdims=True) * (1 - c)


@dataclass(frozen=True)
class Layout:
    """Branches and leaves at rest, in world coordinates.

    Attributes
    ----------
    parent : ndarray of int, shape (B,)
        Parent branch, -1 for a root, parents first.
    branch_rest : ndarray of shape (B, 4, 4)
    branch_length, branch_thickness : ndarray of shape (B,)
        Metres (thickness = base diameter).
    leaf_branch : ndarray of int, shape (L,)
        The twig each leaf hangs on.
    leaf_rest : ndarray of shape (L, 4, 4)
        Each leaf's frame at rest (origin on its twig's axis).
    leaf_scale : ndarray of shape (L,)
        Size of each leaf relative to the species' lamina and petiole.
    """

    parent: NDArray[np.intp]
    branch_rest: NDArray[np.float64]
    branch_length: NDArray[np.float64]
    branch_thickness: NDArray[np.float64]
    leaf_branch: NDArray[np.intp]
    leaf_rest: NDArray[np.float64]
    leaf_scale: NDArray[np.float64]

    @property
    def n_leaves(self) -> int:
        return int(self.leaf_branch.size)


def _twig_leaves(base: NDArray, direction: NDArray, length: NDArray, pairs: int,
                 divergence: NDArray, roll: NDArray) -> tuple[NDArray, NDArray]:
    """Opposite, decussate leaf frames along twigs: ``(n_twigs, 2·pairs, 4, 4)``.

    Node k (k = 0 at the twig's tip) carries two leaves at azimuths 90°·k and 90°·k + 180°
    around the twig, each leaning ``divergence`` away from the twig axis.
    """
    n = base.shape[0]
    d = _unit(direction)
    helper = np.where(np.abs(d[:, 1:2]) < 0.95, UP, [1.0, 0.0, 0.0])
    e1 = _unit(np.cross(helper, d))
    e2 = np.cross(d, e1)
    k = np.arange(pairs)
    side = np.arange(2)
    az = (0.5 * math.pi * k)[:, None] + (math.pi * side)[None, :]          # (pairs, 2)
    az = az.reshape(-1)                                                     # (2·pairs,)
    s = (1.0 - (k + 0.15) / pairs)[:, None].repeat(2, 1).reshape(-1)       # tip first
    radial = (np.cos(az)[None, :, None] * e1[:, None] + np.sin(az)[None, :, None] * e2[:, None])
    div = divergence.reshape(n, 2 * pairs)[..., None]
    z = np.cos(div) * d[:, None] + np.sin(div) * radial
    origin = base[:, None] + (s[None, :, None] * length[:, None, None]) * d[:, None]
    frames = mat_frame(origin, z, UP)
    # Roll each leaf about its petiole by a little, from the seed.
    r = roll.reshape(n, 2 * pairs)
    x = frames[..., :3, 0].copy()  # copies: the roll below overwrites both columns
    y = frames[..., :3, 1].copy()
    frames[..., :3, 0] = np.cos(r)[..., None] * x + np.sin(r)[..., None] * y
    frames[..., :3, 1] = -np.sin(r)[..., None] * x + np.cos(r)[..., None] * y
    return frames, origin


def single_leaf(*, twig_length: float = 0.08, twig_thickness: float = 0.003,
                elevation: float = 0.35) -> Layout:
    """One leaf at the tip of a short twig (the paper's setting).

    The twig rises from the origin along world +X tilted up by ``elevation`` radians; the
    leaf continues it, lamina facing up.
    """
    ell = check_real("twig_length", twig_length, lo=0.0, lo_open=True, error=MotionError)
    th = check_real("twig_thickness", twig_thickness, lo=0.0, lo_open=True, error=MotionError)
    el = check_real("elevation", elevation, lo=-math.pi / 2, hi=math.pi / 2, error=MotionError)
    d = np.array([math.cos(el), math.sin(el), 0.0])
    twig_rest = mat_frame(np.zeros(3), d)[None]
    leaf = mat_frame(ell * d, d)[None]
    return Layout(parent=np.array([-1], dtype=np.intp), branch_rest=twig_rest,
                  branch_length=np.array([ell]), branch_thickness=np.array([th]),
                  leaf_branch=np.zeros(1, dtype=np.intp), leaf_rest=leaf,
                  leaf_scale=np.ones(1))


def twig(*, pairs: int = 3, length: float = 0.2, thickness: float = 0.004,
         elevation: float = 0.5, divergence: float = 0.9, variation: float = 0.0,
         rng: RngLike = 0) -> Layout:
    """A twig with ``pairs`` opposite, decussate leaf pairs (*Cornus walteri*).

    Parameters
    ----------
    pairs : int
        Leaf pairs, ≥ 1.
    length, thickness : float
        The twig's, metres.
    elevation : float
        Twig direction above horizontal (towards world +X), radians.
    divergence : float
        Angle between petiole and twig, radians.
    variation : float
        Relative spread of leaf size and angles drawn from ``rng`` (0 = none).
    rng : int, Generator, SeedSequence or None
    """
    pairs = check_int("pairs", pairs, lo=1, hi=1000, error=MotionError)
    ell = check_real("length", length, lo=0.0, lo_open=True, error=MotionError)
    th = check_real("thickness", thickness, lo=0.0, lo_open=True, error=MotionError)
    el = check_real("elevation", elevation, lo=-math.pi / 2, hi=math.pi / 2, error=MotionError)
    dv = check_real("divergence", divergence, lo=0.0, hi=math.pi / 2, error=MotionError)
    var = check_real("variation", variation, lo=0.0, hi=1.0, error=MotionError)
    g = as_generator(rng)
    n = 2 * pairs
    scale, div, roll = _leaf_variation(g, n, var, dv)
    d = np.array([[math.cos(el), math.sin(el), 0.0]])
    frames, _ = _twig_leaves(np.zeros((1, 3)), d, np.array([ell]), pairs, div, roll)
    return Layout(parent=np.array([-1], dtype=np.intp), branch_rest=mat_frame(np.zeros(3), d),
                  branch_length=np.array([ell]), branch_thickness=np.array([th]),
                  leaf_branch=np.zeros(n, dtype=np.intp), leaf_rest=frames.reshape(n, 4, 4),
                  leaf_scale=scale)


def _leaf_variation(g: np.random.Generator, n: int, var: float,
                    divergence: float) -> tuple[NDArray, NDArray, NDArray]:
    # Drawn in leaf order from the generator alone: independent of where leaves sit.
    u = g.uniform(-1.0, 1.0, size=(3, n))
    scale = 1.0 + 0.3 * var * u[0]
    div = np.clip(divergence + 0.35 * var * u[1], 0.0, math.pi / 2)
    roll = 0.5 * var * u[2]
    return scale, div, roll


def canopy(n_leaves: int, *, rng: RngLike = 0, height: float = 3.0, pairs: int = 3,
           variation: float = 0.3, branches: int | None = None) -> Layout:
    """A procedural tree: trunk → main branches → twigs with opposite leaf pairs.

    Parameters
    ----------
    n_leaves : int
        Leaves (rounded up to whole twigs of ``2·pairs`` and then cut to ``n_leaves``).
    rng : int, Generator, SeedSequence or None
        Draws the branching, the twig directions and the per-leaf variation.
    height : float
        Trunk length, metres.
    pairs : int
        Leaf pairs per twig.
    variation : float
        Per-leaf spread of size and angles, 0-1.
    branches : int, optional
        Main branches on the trunk, 1-1000 (``n_main``). Default None: about the square
        root of the twig count, at most 48, so the tree grows with ``n_leaves``. Fixing it
        keeps the structure (and the branches posed per frame) the same across leaf counts;
        with more branches than twigs some main branches carry none.

    Returns
    -------
    Layout
        ``1 + n_main + n_twigs`` branches (``n_twigs = ceil(n_leaves / (2·pairs))``),
        ``n_leaves`` leaves. Built with array operations only (10^6 leaves take about a
        second).
    """
    n = check_int("n_leaves", n_leaves, lo=1, hi=10_000_000, error=MotionError)
    h = check_real("height", height, lo=0.0, lo_open=True, error=MotionError)
    pairs = check_int("pairs", pairs, lo=1, hi=100, error=MotionError)
    var = check_real("variation", variation, lo=0.0, hi=1.0, error=MotionError)
    if branches is not None:
        branches = check_int("branches", branches, lo=1, hi=1000, error=MotionError)
    g = as_generator(rng)
    per_twig = 2 * pairs
    n_twigs = -(-n // per_twig)
    n_main = int(np.clip(round(math.sqrt(n_twigs)), 1, 48)) if branches is None else branches

    trunk = mat_frame(np.zeros(3), UP)[None]
    # Main branches: from 35-95 % up the trunk, any azimuth, 25-65° above horizontal.
    at = h * g.uniform(0.35, 0.95, n_main)
    az = g.uniform(0.0, 2 * math.pi, n_main)
    el = g.uniform(0.45, 1.15, n_main)
    d_main = np.stack([np.cos(el) * np.cos(az), np.sin(el), np.cos(el) * np.sin(az)], -1)
    base_main = at[:, None] * UP
    len_main = h * g.uniform(0.3, 0.55, n_main)
    main = mat_frame(base_main, d_main, UP)

    # Twigs: round-robin over the main branches, 25-100 % along, 40-70° off the branch.
    owner = np.arange(n_twigs) % n_main
    s = g.uniform(0.25, 1.0, n_twigs) * len_main[owner]
    psi = g.uniform(0.0, 2 * math.pi, n_twigs)
    off = g.uniform(0.7, 1.2, n_twigs)
    dm = d_main[owner]
    helper = np.where(np.abs(dm[:, 1:2]) < 0.95, UP, [1.0, 0.0, 0.0])
    e1 = _unit(np.cross(helper, dm))
    radial = _rotate(e1, dm, psi)
    d_twig = np.cos(off)[:, None] * dm + np.sin(off)[:, None] * radial
    d_twig[:, 1] += 0.3  # twigs turn a little towards the light
    d_twig = _unit(d_twig)
    base_twig = base_main[owner] + s[:, None] * dm
    len_twig = 0.15 * g.uniform(0.7, 1.3, n_twigs)
    twigs = mat_frame(base_twig, d_twig, UP)

    scale, div, roll = _leaf_variation(g, n_twigs * per_twig, var, 0.9)
    frames, _ = _twig_leaves(base_twig, d_twig, len_twig, pairs, div, roll)
    leaf_rest = frames.reshape(-1, 4, 4)[:n]
    leaf_branch = (1 + n_main + np.arange(n) // per_twig).astype(np.intp)

    parent = np.concatenate([[-1], np.zeros(n_main), 1 + owner]).astype(np.intp)
    return Layout(
        parent=parent,
        branch_rest=np.concatenate([trunk, main, twigs]),
        branch_length=np.concatenate([[h], len_main, len_twig]),
        branch_thickness=np.concatenate([[0.06 * h], np.maximum(0.02, 0.05 * len_main),
                                         np.full(n_twigs, 0.004)]),
        leaf_branch=leaf_branch, leaf_rest=leaf_rest, leaf_scale=scale[:n],
    )
