"""Where branches and leaves sit at rest: a single leaf, a twig, a canopy, trees, a grove.

A :class:`Layout` is pure geometry at rest, in world coordinates: branch frames (origin at
the base, +Z along the branch), leaf frames (origin at the petiole base on its twig, +Z
along the petiole, +Y the lamina normal) and per-leaf sizes. It knows no wind and no
noise; :func:`leafwind.motion.build_rig` turns it into a :class:`~leafwind.motion.Rig`.

Every per-leaf variation (size, orientation) is drawn from the seed in leaf order, never
from a leaf's position, so neighbours do not vary in step.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._rng import RngLike, as_generator
from leafwind._validate import check_int, check_real
from leafwind.errors import MotionError

__all__ = ["LAYOUTS", "TREE_PRESETS", "Layout", "canopy", "grove", "mat_frame", "single_leaf",
           "tree", "twig"]

LAYOUTS = ("single", "twig", "canopy", "tree", "grove")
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
    branch_top : ndarray of shape (B,), optional
        Each branch's top diameter over its base diameter (the bark tube's taper). None:
        :data:`DEFAULT_TOP_RATIO` for every branch.
    branch_stem : ndarray of int, shape (B,), optional
        The first segment of the stem each branch belongs to (a curved stem is a chain of
        straight segments, each a branch whose parent is the previous one). The segments
        of a stem share its sway (see :meth:`sway_share`). None: every branch is a stem.
    ground : float, optional
        Height (y) of the ground the layout stands on (0 for trees); None: no ground of
        its own (the renderer puts one below the scene).
    """

    parent: NDArray[np.intp]
    branch_rest: NDArray[np.float64]
    branch_length: NDArray[np.float64]
    branch_thickness: NDArray[np.float64]
    leaf_branch: NDArray[np.intp]
    leaf_rest: NDArray[np.float64]
    leaf_scale: NDArray[np.float64]
    branch_top: NDArray[np.float64] | None = None
    branch_stem: NDArray[np.intp] | None = None
    ground: float | None = None

    @property
    def n_leaves(self) -> int:
        return int(self.leaf_branch.size)

    @property
    def top_ratio(self) -> NDArray[np.float64]:
        """Top over base diameter of each branch's bark tube, (B,)."""
        if self.branch_top is None:
            return np.full(self.parent.size, DEFAULT_TOP_RATIO)
        return self.branch_top

    def sway_share(self) -> tuple[NDArray, NDArray, NDArray, NDArray[np.intp]]:
        """How the segments of a stem share its sway: ``(length, thickness, weight, stem)``.

        ``length`` and ``thickness`` (B,) are those of the stem each branch belongs to (its
        whole length, its base diameter): the sway amplitude is the stem's. ``weight``
        (B,) splits it over the stem's segments like a cantilever's curvature, largest at
        the base: segment k of n gets ``(n − k − ½) / (n² / 2)`` (equal segments), so the
        weights of a stem sum to 1 and a stem of 8 segments turns at its tip by the
        stem's amplitude, not 8 times it. Every segment reads the stem's noise, so the
        stem bends as one.
        """
        n = self.parent.size
        stem = np.arange(n) if self.branch_stem is None else self.branch_stem
        length = np.bincount(stem, weights=self.branch_length, minlength=n)[stem]
        thickness = self.branch_thickness[stem]
        start = np.zeros(n)
        for b in np.flatnonzero(stem != np.arange(n)):  # chains only; parents come first
            start[b] = start[self.parent[b]] + self.branch_length[self.parent[b]]
        mid = start + 0.5 * self.branch_length
        w = self.branch_length * (length - mid)
        total = np.bincount(stem, weights=w, minlength=n)[stem]
        return length, thickness, w / total, stem


#: The bark tube's top/base diameter ratio of a layout that gives none.
DEFAULT_TOP_RATIO = 0.55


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


def _tree_presets() -> tuple[str, ...]:
    from leafwind.motion._weber_penn import preset_names

    return preset_names()


#: The tree presets (``preset=`` of :func:`tree` and :func:`grove`): the TOML files in
#: ``leafwind/data/trees``, see docs/trees.md.
TREE_PRESETS = _tree_presets()


def _check_preset(preset: Any) -> Any:
    """The preset's parameters: a built-in name or a ``.toml`` file's (checked)."""
    from leafwind.motion._weber_penn import resolve_preset

    return resolve_preset(preset)


def _tree_arrays(p: Any, n_leaves: int | None, g: np.random.Generator,
                 variation: float) -> dict[str, NDArray]:
    from leafwind.motion._weber_penn import build

    n = p.leaves if n_leaves is None else n_leaves
    return build(p, g, n, variation)


def _layout_of(parts: list[dict[str, NDArray]], offsets: NDArray) -> Layout:
    """One layout from trees' arrays, each moved by its ``offsets`` row (x, 0, z)."""
    nb = np.cumsum([0] + [p["parent"].size for p in parts])
    cat = {}
    for key in ("parent", "stem", "leaf_branch"):
        cat[key] = np.concatenate([np.where(p[key] >= 0, p[key] + nb[i], -1) if key == "parent"
                                   else p[key] + nb[i] for i, p in enumerate(parts)])
    rest, leaf = [], []
    for p, off in zip(parts, offsets, strict=True):
        r = p["rest"].copy()
        r[:, :3, 3] += off
        lr = p["leaf_rest"].copy()
        lr[:, :3, 3] += off
        rest.append(r)
        leaf.append(lr)
    r0 = np.concatenate([p["r0"] for p in parts])
    r1 = np.concatenate([p["r1"] for p in parts])
    return Layout(parent=cat["parent"].astype(np.intp), branch_rest=np.concatenate(rest),
                  branch_length=np.concatenate([p["length"] for p in parts]),
                  branch_thickness=2.0 * r0, leaf_branch=cat["leaf_branch"].astype(np.intp),
                  leaf_rest=np.concatenate(leaf),
                  leaf_scale=np.concatenate([p["leaf_scale"] for p in parts]),
                  branch_top=r1 / r0, branch_stem=cat["stem"].astype(np.intp), ground=0.0)


def tree(n_leaves: int | None = None, *, preset: str | os.PathLike[str] = "cornus-walteri",
         rng: RngLike = 0,
         variation: float = 0.2, position: ArrayLike = (0.0, 0.0)) -> Layout:
    """A tree of Weber & Penn's model, standing on the ground (y = 0).

    Parameters
    ----------
    n_leaves : int, optional
        Leaves (None: the preset's). Only the twigs change with it (their number per
        stem, in proportion): the trunk and branches, and so the branches posed per frame,
        stay those of the preset and seed.
    preset : str or path-like
        One of :data:`TREE_PRESETS` (docs/trees.md), or a ``.toml`` file written like
        them (a preset of your own; every key checked).
    rng : int, Generator, SeedSequence or None
        Draws the whole tree (lengths, angles, curves) and the per-leaf variation.
    variation : float
        Per-leaf spread of size and angles, 0-1.
    position : (float, float)
        ``(x, z)`` of the trunk's base, metres.

    Returns
    -------
    Layout
        Branches parents first: the trunk's segments, then each level's stems (each a
        chain of straight segments), the twigs last; ``branch_top``, ``branch_stem`` set,
        ``ground = 0``.

    References
    ----------
    J. Weber and J. Penn, "Creation and rendering of realistic trees", SIGGRAPH 1995.
    """
    params = _check_preset(preset)
    if n_leaves is not None:
        n_leaves = check_int("n_leaves", n_leaves, lo=1, hi=10_000_000, error=MotionError)
    var = check_real("variation", variation, lo=0.0, hi=1.0, error=MotionError)
    pos = _xz(position, "position")
    g = as_generator(rng)
    return _layout_of([_tree_arrays(params, n_leaves, g, var)],
                      np.array([[pos[0], 0.0, pos[1]]]))


def _xz(value: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64)
    if a.shape[-1:] != (2,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1e4):
        raise MotionError(param=name, value=np.asarray(value).tolist(),
                          allowed="(x, z) pairs of finite numbers, |x|, |z| ≤ 10^4 m")
    return a


def _crown_radius(part: dict[str, NDArray]) -> float:
    """Horizontal reach of a tree from its trunk's base, metres."""
    pts = np.concatenate([part["rest"][:, :3, 3], part["leaf_rest"][:, :3, 3]])
    return float(np.max(np.hypot(pts[:, 0], pts[:, 2]))) + 0.1


def grove(trees: int | None = None, *, positions: ArrayLike | None = None,
          preset: str | os.PathLike[str] = "cornus-walteri", n_leaves: int | None = None,
          rng: RngLike = 0,
          variation: float = 0.2) -> Layout:
    """Several trees on the ground: ``trees`` placed at random, or at ``positions``.

    Parameters
    ----------
    trees : int, optional
        How many trees, 1-1000, placed by dart throwing (Poisson-disc) so that no two
        crowns overlap: each tree in turn at the first of up to 100 random points in a
        square (about 2.5 times the crowns' area) at least the sum of the two crown radii
        from every tree placed, the square grown by 10 % when none is. Default: 5 when
        ``positions`` is not given.
    positions : array_like of shape (N, 2), optional
        ``(x, z)`` of each trunk, metres (instead of ``trees``).
    preset : str or path-like
        Every tree's preset (:data:`TREE_PRESETS`, or a ``.toml`` preset file).
    n_leaves : int, optional
        Leaves of each tree (None: the preset's).
    rng : int, Generator, SeedSequence or None
        Tree i is drawn from ``SeedSequence([seed, i])`` (its own seed), the placement from
        ``SeedSequence([seed, 1_000_003])``.

    Returns
    -------
    Layout
        The trees in order, each tree's branches parents first: branch 0 is the first
        tree's trunk.
    """
    params = _check_preset(preset)
    if trees is not None and positions is not None:
        raise MotionError(param="positions", allowed="either trees or positions, not both")
    if positions is not None:
        pos = _xz(positions, "positions").reshape(-1, 2)
        if pos.shape[0] == 0 or np.asarray(positions).ndim != 2:
            raise MotionError(param="positions", value=np.asarray(positions).tolist(),
                              allowed="a list of (x, z) pairs, at least one")
        if pos.shape[0] > 1000:
            raise MotionError(param="positions", value=f"{pos.shape[0]} trees",
                              allowed="at most 1000")
        count = pos.shape[0]
    else:
        count = check_int("trees", 5 if trees is None else trees, lo=1, hi=1000,
                          error=MotionError)
    if n_leaves is not None:
        n_leaves = check_int("n_leaves", n_leaves, lo=1, hi=10_000_000, error=MotionError)
    var = check_real("variation", variation, lo=0.0, hi=1.0, error=MotionError)
    seed = _seed_of(rng)
    parts = [_tree_arrays(params, n_leaves, np.random.default_rng(
        np.random.SeedSequence([seed, i])), var) for i in range(count)]
    if positions is None:
        radii = np.array([_crown_radius(p) for p in parts])
        pos = _place(radii, np.random.default_rng(np.random.SeedSequence([seed, 1_000_003])))
    offsets = np.stack([pos[:, 0], np.zeros(count), pos[:, 1]], -1)
    return _layout_of(parts, offsets)


def _seed_of(rng: RngLike) -> int:
    if isinstance(rng, int) and not isinstance(rng, bool) and rng >= 0:
        return rng
    return int(as_generator(rng).integers(0, 2**63 - 1))


def _place(radii: NDArray, g: np.random.Generator) -> NDArray[np.float64]:
    """Dart throwing: centres ``(N, 2)`` whose discs of ``radii`` do not overlap."""
    side = math.sqrt(2.5 * float(np.sum(math.pi * radii**2)))
    placed: list[NDArray] = []
    for r in radii:
        while True:
            cand = g.uniform(-side / 2, side / 2, size=(100, 2))
            if not placed:
                placed.append(np.zeros(2) if len(radii) == 1 else cand[0])
                break
            p = np.array(placed)
            rr = radii[: len(placed)]
            ok = np.all(np.linalg.norm(cand[:, None] - p[None], axis=-1) >= r + rr[None], axis=1)
            if np.any(ok):
                placed.append(cand[int(np.argmax(ok))])
                break
            side *= 1.1
    return np.array(placed)
