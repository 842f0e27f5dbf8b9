"""Weber & Penn's parametric trees, built as chains of straight branch segments.

A level-``n`` stem is a chain of ``curve_res`` straight segments; each segment is one branch
of the layout whose parent is the previous segment, so the sway of
:class:`~leafwind.motion.BranchSet` bends the whole stem and its children stay joined.
Children start on their parent's bark (offset from its axis by its radius there) and point
away from it. The last level is the twigs: straight, one segment, each with opposite,
decussate leaf pairs (*Cornus walteri*), lamina facing up. ``docs/trees.md`` has the model,
the parameters and the presets.

Structural stems (hundreds) are grown one by one; twigs and leaves (up to 10^6 and more)
are placed with array operations.

References
----------
J. Weber and J. Penn, "Creation and rendering of realistic trees", SIGGRAPH 1995,
pp. 119-128. Blender's Sapling add-on implements the same model.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind._budget import TREE_STRUCTURE_MAX

UP = np.array([0.0, 1.0, 0.0])

#: Weber & Penn's crown shapes (ShapeRatio's first argument), by name.
SHAPES = ("conical", "spherical", "hemispherical", "cylindrical", "tapered-cylindrical",
          "flame", "inverse-conical", "tend-flame")


def shape_ratio(shape: str, r: NDArray | float) -> NDArray:
    """Weber & Penn's ShapeRatio: relative length of a branch at ``r`` in [0, 1] (0 at the
    top of the crown, 1 at its base)."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0)
    if shape == "conical":
        return 0.2 + 0.8 * r
    if shape == "spherical":
        return 0.2 + 0.8 * np.sin(math.pi * r)
    if shape == "hemispherical":
        return 0.2 + 0.8 * np.sin(0.5 * math.pi * r)
    if shape == "cylindrical":
        return np.ones_like(r)
    if shape == "tapered-cylindrical":
        return 0.5 + 0.5 * r
    if shape == "flame":
        return np.where(r <= 0.7, r / 0.7, (1.0 - r) / 0.3)
    if shape == "inverse-conical":
        return 1.0 - 0.8 * r
    if shape == "tend-flame":
        return np.where(r <= 0.7, 0.5 + 0.5 * r / 0.7, 0.5 + 0.5 * (1.0 - r) / 0.3)
    raise ValueError(shape)


@dataclass(frozen=True)
class StemLevel:
    """One level's parameters (Weber & Penn's ``n...`` columns); angles in degrees."""

    length: float = 1.0           # nLength: fraction of the parent's length (level 0: of scale)
    length_v: float = 0.0         # nLengthV
    taper: float = 1.0            # nTaper, 0 (cylinder) - 1 (cone to a point)
    curve_res: int = 3            # nCurveRes: segments of the stem
    curve: float = 0.0            # nCurve: total turn towards the sky (degrees)
    curve_back: float = 0.0       # nCurveBack: turn of the second half (0: none)
    curve_v: float = 0.0          # nCurveV: random turn per stem
    seg_splits: float = 0.0       # nSegSplits: forks per segment boundary (error-diffused)
    split_angle: float = 0.0      # nSplitAngle
    split_angle_v: float = 0.0    # nSplitAngleV
    down_angle: float = 45.0      # nDownAngle: angle from the parent's axis
    down_angle_v: float = 0.0     # nDownAngleV (< 0: varies along the parent, the paper's)
    rotate: float = 140.0         # nRotate: azimuth step between nodes along the parent
    rotate_v: float = 0.0         # nRotateV
    branches: int = 0             # nBranches: children of this level on a parent (max)
    whorl: int = 1                # stems per node (2: opposite; leafwind's extension)


@dataclass(frozen=True)
class TreeParams:
    """A whole tree: Weber & Penn's tree-wide parameters, the levels and the twigs."""

    levels: tuple[StemLevel, ...]  # levels[0] is the trunk (or the cut branch)
    shape: str = "tend-flame"
    base_size: float = 0.3         # BaseSize: bare fraction of the trunk
    scale: float = 5.0             # Scale: tree size, metres
    scale_v: float = 0.0           # ScaleV
    ratio: float = 0.015           # Ratio: trunk base radius / trunk length
    ratio_power: float = 1.2       # RatioPower: child radius = parent's · (lc / lp)^this
    flare: float = 0.5             # Flare: trunk base radius gain
    attraction_up: float = 0.0     # AttractionUp: turn towards the sky of levels ≥ 2
    leaves: int = 3000             # leaves of the tree when ``count`` is not given
    pairs: int = 3                 # leaf pairs per twig
    twig_length: float = 0.12      # metres
    twig_length_v: float = 0.2     # relative
    twig_thickness: float = 0.004  # base diameter, metres
    twig_down_angle: float = 50.0  # degrees off the parent
    twig_down_angle_v: float = 10.0
    twig_start: float = 0.25       # twigs from this fraction of a stem to its tip
    twig_up: float = 0.3           # turn of the twigs towards the light (added to +Y)
    leaf_scale: float = 1.0        # size of the leaves relative to the species'
    min_radius: float = 0.0015     # metres
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    elevation: float = 90.0        # the root's direction above the horizon, degrees
    azimuth: float = 0.0           # degrees about +Y, 0 = towards +X
    description: str = ""


@dataclass
class _Stem:
    level: int
    segs: list[int]
    seg_len: float
    length: float            # own chain length
    z0: float                # offset of its base along the stem it forked from (0 if none)
    full: float              # length of the stem it forked from (its own if none)
    r_base: float            # radius at z = 0 of the original stem
    offset: float            # its offset on its parent (for the child formulas)
    parent_len: float        # its parent stem's length
    fork_scale: float = 1.0


class _Builder:
    def __init__(self, p: TreeParams, g: np.random.Generator) -> None:
        self.p, self.g = p, g
        self.base: list[NDArray] = []
        self.frame: list[NDArray] = []   # 3x3 columns x, y, z
        self.length: list[float] = []
        self.r0: list[float] = []
        self.r1: list[float] = []
        self.parent: list[int] = []
        self.stem_of: list[int] = []     # the stem's first segment
        self.stems: list[_Stem] = []

    # ------------------------------------------------------------ radius along a stem
    def radius(self, st: _Stem, z: float) -> float:
        """Radius at ``z`` metres along ``st`` (its own coordinate)."""
        lv = self.p.levels[st.level]
        u = (st.z0 + z) / st.full
        r = st.r_base * (1.0 - lv.taper * u)
        if st.level == 0 and self.p.flare > 0:
            y = max(0.0, 1.0 - 8.0 * u)
            r *= 1.0 + self.p.flare * (100.0 ** y - 1.0) / 100.0
        return max(r * st.fork_scale, self.p.min_radius)

    # ------------------------------------------------------------------ growing
    def grow(self, level: int, base: NDArray, frame: NDArray, length: float, r_base: float,
             parent_seg: int, offset: float, parent_len: float) -> None:
        lv = self.p.levels[level]
        res = max(1, int(lv.curve_res))
        st = _Stem(level, [], length / res, length, 0.0, length, r_base, offset, parent_len)
        self._chain(st, base, frame, 0, res, parent_seg, [0.0])

    def _bend(self, frame: NDArray, angle: float) -> NDArray:
        # Turn the stem towards the frame's +Y (the sky side) by ``angle`` radians.
        return _rot(frame[:, 0], -angle) @ frame

    def _chain(self, st: _Stem, base: NDArray, frame: NDArray, k0: int, res: int,
               parent_seg: int, err: list[float]) -> None:
        p, g = self.p, self.g
        lv = p.levels[st.level]
        self.stems.append(st)
        first = len(self.length)
        pos = base.copy()
        prev = parent_seg
        half = max(1, res // 2)
        curve_v = math.radians(lv.curve_v) / res
        for k in range(k0, res):
            if k > k0 or k0 > 0:
                if lv.curve_back == 0.0:
                    bend = math.radians(lv.curve) / res
                else:
                    bend = math.radians(lv.curve if k < half else lv.curve_back) / half
                frame = self._bend(frame, bend)
                if curve_v > 0:
                    axis = frame[:, 0] * math.cos(a := g.uniform(0, 2 * math.pi)) \
                        + frame[:, 1] * math.sin(a)
                    frame = _rot(axis, g.uniform(-curve_v, curve_v)) @ frame
                if st.level >= 2 and p.attraction_up != 0.0:
                    decl = math.acos(float(np.clip(frame[:, 2] @ UP, -1.0, 1.0)))
                    frame = self._bend(frame, p.attraction_up * decl / res)
                frame = _reframe(frame)
            if k > k0 and lv.seg_splits > 0.0:
                err[0] += lv.seg_splits
                if err[0] >= 1.0:
                    err[0] -= 1.0
                    frame = self._fork(st, pos, frame, k, res, prev, err)
            z = (k - k0) * st.seg_len
            idx = len(self.length)
            if idx >= TREE_STRUCTURE_MAX:
                from leafwind.errors import MotionError

                raise MotionError(param="preset", value=f"over {TREE_STRUCTURE_MAX:,} "
                                  "structural branches", allowed="a tree of at most "
                                  f"{TREE_STRUCTURE_MAX:,} (fewer branches per level)")
            self.base.append(pos.copy())
            self.frame.append(frame.copy())
            self.length.append(st.seg_len)
            self.r0.append(self.radius(st, z))
            self.r1.append(self.radius(st, z + st.seg_len))
            self.parent.append(prev)
            self.stem_of.append(first)
            st.segs.append(idx)
            prev = idx
            pos = pos + st.seg_len * frame[:, 2]

    def _fork(self, st: _Stem, pos: NDArray, frame: NDArray, k: int, res: int, prev: int,
              err: list[float]) -> NDArray:
        """Split the stem at segment boundary ``k``: the clone grows the remaining
        segments as a stem of its own; returns the frame the stem itself goes on with."""
        lv, g = self.p.levels[st.level], self.g
        ang = math.radians(lv.split_angle + g.uniform(-lv.split_angle_v, lv.split_angle_v))
        psi = g.uniform(0.0, 2 * math.pi)
        axis = frame[:, 0] * math.cos(psi) + frame[:, 1] * math.sin(psi)
        scale = st.fork_scale / math.sqrt(2.0)
        # Every stem of a chain starts at 0 with the same segment length: the clone's base
        # is k segments along the original stem.
        clone = _Stem(st.level, [], st.seg_len, st.seg_len * (res - k), k * st.seg_len,
                      st.full, st.r_base, st.offset, st.parent_len, scale)
        # The stem keeps its own segments after this one; the clone's come after them.
        self._pending.append((clone, pos.copy(), _reframe(_rot(axis, -ang / 2) @ frame), k,
                              res, prev, err))
        st.fork_scale = scale
        return _reframe(_rot(axis, ang / 2) @ frame)

    _pending: list

    def grow_level(self, level: int, stems: list[_Stem]) -> None:
        """Grow every child stem of ``level`` on ``stems`` (of level - 1)."""
        p, g = self.p, self.g
        lv = p.levels[level]
        for st in stems:
            n_max = lv.branches
            if level == 1:
                n = n_max
            elif level == 2:
                lmax = p.levels[level - 1].length
                n = n_max * (0.2 + 0.8 * (st.length / max(st.parent_len, 1e-9)) / lmax)
            else:
                n = n_max * (1.0 - 0.5 * st.offset / max(st.parent_len, 1e-9))
            n = round(n * st.length / max(st.full, 1e-9))
            whorl = max(1, lv.whorl)
            nodes = n // whorl
            if nodes <= 0:
                continue
            lo = 0.0
            if st.level == 0:
                lo = max(0.0, p.base_size * st.full - st.z0)
            else:
                # Start past the bark of the stem this one hangs on.
                lo = 3.0 * self.r0[st.segs[0]]
            span = st.length - lo
            if span <= 0:
                continue
            rot = g.uniform(0, 2 * math.pi)
            for j in range(nodes):
                zj = lo + span * (j + 0.5 + 0.3 * g.uniform(-1, 1)) / nodes
                zj = min(max(zj, lo), st.length * 0.999)
                step = lv.rotate + g.uniform(-lv.rotate_v, lv.rotate_v)
                rot = (rot + math.radians(step)) if lv.rotate >= 0 else \
                    (rot + math.pi + math.radians(step))
                for w in range(whorl):
                    self._child(level, st, zj, rot + 2 * math.pi * w / whorl)

    def _child(self, level: int, st: _Stem, z: float, azimuth: float) -> None:
        p, g = self.p, self.g
        lv = p.levels[level]
        k = min(int(z / st.seg_len), len(st.segs) - 1)
        seg = st.segs[k]
        t = z - k * st.seg_len
        f = self.frame[seg]
        axis_pt = self.base[seg] + t * f[:, 2]
        r_par = self.r0[seg] + (self.r1[seg] - self.r0[seg]) * t / st.seg_len
        zg = st.z0 + z  # along the original stem
        lmax = lv.length + g.uniform(-lv.length_v, lv.length_v)
        if level == 1:
            lbase = p.base_size * st.full
            ratio = (st.full - zg) / max(st.full - lbase, 1e-9)
            length = st.full * lmax * float(shape_ratio(p.shape, ratio))
        else:
            length = lmax * (st.full - 0.6 * zg)
        if length <= 1e-4:
            return
        if lv.down_angle_v >= 0:
            down = lv.down_angle + g.uniform(-lv.down_angle_v, lv.down_angle_v)
        else:
            lbase = p.base_size * st.full if st.level == 0 else 0.0
            r = (st.full - zg) / max(st.full - lbase, 1e-9)
            down = lv.down_angle + lv.down_angle_v * (1 - 2 * float(shape_ratio("conical", r)))
        down = math.radians(float(np.clip(down, 5.0, 175.0)))
        radial = f[:, 0] * math.cos(azimuth) + f[:, 1] * math.sin(azimuth)
        d = math.cos(down) * f[:, 2] + math.sin(down) * radial
        r_child = min(st.r_base * st.fork_scale * (length / st.full) ** p.ratio_power, r_par)
        base = axis_pt + r_par * radial
        trunk_check = self._trunk_clear
        if trunk_check is not None and not trunk_check(base, d, length, level):
            # Mirror the azimuth away from the trunk; drop the stem if that fails too.
            radial = -radial
            d = math.cos(down) * f[:, 2] + math.sin(down) * radial
            base = axis_pt + r_par * radial
            if not trunk_check(base, d, length, level):
                return
        self._pending = []
        self.grow(level, base, _frame_of(d), length, r_child, seg, zg, st.full)
        self._flush()

    _trunk_clear = None

    def _flush(self) -> None:
        while self._pending:
            clone, pos, frame, k, res, prev, err = self._pending.pop(0)
            self._chain(clone, pos, frame, k, res, prev, err)


def _rot(axis: NDArray, angle: float) -> NDArray:
    """3x3 rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _frame_of(d: NDArray) -> NDArray:
    """Columns x, y, z with z = ``d`` and y as close to the sky as possible."""
    z = d / np.linalg.norm(d)
    y = UP - (UP @ z) * z
    if np.linalg.norm(y) < 1e-9:
        y = np.array([1.0, 0.0, 0.0]) - z[0] * z
    y /= np.linalg.norm(y)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _reframe(frame: NDArray) -> NDArray:
    """Keep z, turn y back towards the sky (the curve's side stays 'up')."""
    return _frame_of(frame[:, 2])


def _segment_distance(pts: NDArray, a: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
    """Distance of points ``(N, 3)`` to segments ``a, b (M, 3)``: ``(N, M)``, and the
    fraction along each segment of the nearest point."""
    ab = b - a
    ll = np.maximum(np.sum(ab * ab, -1), 1e-18)
    t = np.clip(np.einsum("nmk,mk->nm", pts[:, None] - a[None], ab) / ll, 0.0, 1.0)
    near = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(pts[:, None] - near, axis=-1), t


class TrunkTube:
    """The trunk (level 0 with its forks) as a tube: a point is clear of it when its
    distance to every trunk segment is at least the trunk's radius there."""

    def __init__(self, base: NDArray, top: NDArray, r0: NDArray, r1: NDArray) -> None:
        self.a, self.b, self.r0, self.r1 = base, top, r0, r1

    def clearance(self, pts: NDArray) -> NDArray:
        """Least (distance − radius) of each point ``(N, 3)`` over the trunk's segments."""
        dist, t = _segment_distance(pts, self.a, self.b)
        rad = self.r0[None] + t * (self.r1 - self.r0)[None]
        return np.min(dist - rad, axis=1)


def build(p: TreeParams, g: np.random.Generator, n_leaves: int,
          variation: float = 0.2) -> dict[str, NDArray]:
    """The structural stems and twigs of one tree, and its ``n_leaves`` leaves.

    Returns a dict of arrays: ``parent base frame length r0 r1 stem level`` for the B
    branches (twigs last), ``twig`` (index of each twig's branch), ``twig_base``,
    ``twig_dir``, ``twig_length``.
    """
    from leafwind.motion.layouts import _leaf_variation, _twig_leaves, mat_frame

    b = _Builder(p, g)
    b._pending = []
    scale = p.scale + g.uniform(-p.scale_v, p.scale_v)
    lv0 = p.levels[0]
    length0 = scale * (lv0.length + g.uniform(-lv0.length_v, lv0.length_v))
    el, az = math.radians(p.elevation), math.radians(p.azimuth)
    d0 = np.array([math.cos(el) * math.cos(az), math.sin(el), math.cos(el) * math.sin(az)])
    b.grow(0, np.asarray(p.base, dtype=np.float64), _frame_of(d0), length0,
           p.ratio * length0, -1, 0.0, length0)
    b._flush()
    trunk = [s for s in b.stems if s.level == 0]
    tsegs = [i for s in trunk for i in s.segs]
    base_arr = np.array(b.base)
    tube = TrunkTube(base_arr[tsegs], base_arr[tsegs] + np.array(b.length)[tsegs, None]
                     * np.array(b.frame)[tsegs][:, :, 2], np.array(b.r0)[tsegs],
                     np.array(b.r1)[tsegs])

    def clear(base: NDArray, d: NDArray, length: float, level: int) -> bool:
        # A level-1 stem starts on the trunk's bark; deeper ones must start clear of it.
        pts = base[None] + np.linspace(0.05 if level == 1 else 0.0, 1.0, 9)[:, None] \
            * length * d[None]
        return bool(np.all(tube.clearance(pts) > 0.0))

    b._trunk_clear = clear
    for level in range(1, len(p.levels)):
        parents = [s for s in b.stems if s.level == level - 1]
        b.grow_level(level, parents)

    nb = len(b.length)
    base = np.array(b.base).reshape(nb, 3)
    frame = np.array(b.frame).reshape(nb, 3, 3)
    seg_len = np.array(b.length)
    r0, r1 = np.array(b.r0), np.array(b.r1)

    # ---------------------------------------------------------------- twigs (arrays)
    last = [s for s in b.stems if s.level == len(p.levels) - 1]
    per_twig = 2 * p.pairs
    n_twigs = -(-n_leaves // per_twig)
    w = np.array([float(shape_ratio("tapered-cylindrical", s.offset / max(s.parent_len, 1e-9)))
                  * s.length for s in last])
    counts = _allocate(n_twigs, w)
    owner = np.repeat(np.arange(len(last)), counts)
    rank = np.arange(n_twigs) - np.repeat(np.cumsum(counts) - counts, counts)
    cnt = counts[owner].astype(np.float64)
    s_len = np.array([s.length for s in last])[owner]
    s_seglen = np.array([s.seg_len for s in last])[owner]
    s_nseg = np.array([len(s.segs) for s in last])[owner]
    s_first = np.array([s.segs[0] for s in last])[owner]
    # Twigs in opposite pairs along each stem (decussate), from twig_start to the tip.
    node = rank // 2
    nodes = np.ceil(cnt / 2)
    u = p.twig_start + (1 - p.twig_start) * (node + 0.5 + 0.25 * g.uniform(-1, 1, n_twigs)) / nodes
    z = np.clip(u, 0.0, 0.999) * s_len
    k = np.minimum((z / s_seglen).astype(np.intp), s_nseg - 1)
    seg = s_first + k
    t = z - k * s_seglen
    f = frame[seg]
    axis_pt = base[seg] + t[:, None] * f[:, :, 2]
    r_par = r0[seg] + (r1[seg] - r0[seg]) * t / s_seglen
    azim = 0.5 * math.pi * node + math.pi * (rank % 2) + 0.2 * g.uniform(-1, 1, n_twigs)
    down = np.radians(np.clip(p.twig_down_angle + p.twig_down_angle_v
                              * g.uniform(-1, 1, n_twigs), 20.0, 160.0))
    radial = np.cos(azim)[:, None] * f[:, :, 0] + np.sin(azim)[:, None] * f[:, :, 1]

    def twig_dir(sel: NDArray | slice) -> NDArray:
        # Off the parent by the down angle, turned a little towards the light; with the
        # down angle ≥ 20° the direction still leaves the parent's bark.
        dd = np.cos(down[sel])[:, None] * f[sel, :, 2] + np.sin(down[sel])[:, None] * radial[sel]
        return dd + p.twig_up * UP

    d = twig_dir(slice(None))
    tl = p.twig_length * (1 + p.twig_length_v * g.uniform(-1, 1, n_twigs))
    tbase = axis_pt + r_par[:, None] * radial
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    bad = _twig_hits(tube, tbase, d, tl)
    if np.any(bad):  # mirror the azimuth away from the trunk
        radial[bad] = -radial[bad]
        d[bad] = _unit(twig_dir(bad))
        tbase[bad] = axis_pt[bad] + r_par[bad, None] * radial[bad]
        bad2 = _twig_hits(tube, tbase, d, tl) & bad
        if np.any(bad2):  # still: mostly along the parent stem, off its bark
            d[bad2] = _unit(f[bad2, :, 2] + 0.5 * radial[bad2])

    scale_l, div, roll = _leaf_variation(g, n_twigs * per_twig, variation, 0.9)
    frames, _ = _twig_leaves(tbase, d, tl, p.pairs, div, roll)
    n = n_leaves
    leaf_rest = frames.reshape(-1, 4, 4)[:n]
    leaf_scale = p.leaf_scale * scale_l[:n]

    twig_frames = mat_frame(tbase, d)
    struct = np.zeros((nb, 4, 4))
    struct[:, :3, :3] = frame
    struct[:, :3, 3] = base
    struct[:, 3, 3] = 1.0
    r_tw = np.full(n_twigs, 0.5 * p.twig_thickness)
    r_tw = np.minimum(r_tw, np.maximum(r_par, p.min_radius))
    return {
        "parent": np.concatenate([np.array(b.parent, dtype=np.intp), seg]).astype(np.intp),
        "rest": np.concatenate([struct, twig_frames]),
        "length": np.concatenate([seg_len, tl]),
        "r0": np.concatenate([r0, r_tw]),
        "r1": np.concatenate([r1, 0.7 * r_tw]),
        "stem": np.concatenate([np.array(b.stem_of, dtype=np.intp),
                                nb + np.arange(n_twigs)]).astype(np.intp),
        "level": np.concatenate([np.array([s_level for s_level in _levels(b)], dtype=np.intp),
                                 np.full(n_twigs, len(p.levels), dtype=np.intp)]),
        "leaf_branch": (nb + np.arange(n) // per_twig).astype(np.intp),
        "leaf_rest": leaf_rest,
        "leaf_scale": leaf_scale,
    }


def _levels(b: _Builder) -> list[int]:
    lev = [0] * len(b.length)
    for s in b.stems:
        for i in s.segs:
            lev[i] = s.level
    return lev


def _unit(v: NDArray) -> NDArray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _twig_hits(tube: TrunkTube, base: NDArray, d: NDArray, length: NDArray) -> NDArray[np.bool_]:
    """Twigs (straight) that come inside the trunk's tube."""
    out = np.zeros(base.shape[0], dtype=bool)
    for frac in (0.0, 0.25, 0.5, 0.75, 1.0):
        pts = base + (frac * length)[:, None] * d
        # The trunk is a handful of segments: (N, M) distances in blocks.
        for lo in range(0, pts.shape[0], 1 << 16):
            sl = slice(lo, lo + (1 << 16))
            out[sl] |= tube.clearance(pts[sl]) <= 0.0
    return out


def _allocate(total: int, weights: NDArray) -> NDArray[np.intp]:
    """``total`` split in proportion to ``weights`` (largest remainder), ints summing to it."""
    if weights.size == 0:
        return np.zeros(0, dtype=np.intp)
    w = np.maximum(weights, 0.0)
    w = np.ones_like(w) if w.sum() <= 0 else w
    share = total * w / w.sum()
    base = np.floor(share).astype(np.intp)
    rest = total - int(base.sum())
    if rest > 0:
        order = np.argsort(-(share - base), kind="stable")
        base[order[:rest]] += 1
    return base


# ---------------------------------------------------------------------------- presets
def _preset_dir() -> Any:
    from importlib import resources

    return resources.files("leafwind").joinpath("data/trees")


def preset_names() -> tuple[str, ...]:
    """The tree presets: one TOML file each in ``leafwind/data/trees``."""
    return tuple(sorted(f.name.removesuffix(".toml") for f in _preset_dir().iterdir()
                        if f.name.endswith(".toml")))


#: Allowed values of a preset's keys: (low, high) for numbers (ints where the default is
#: an int), the choices for strings. One table: params_from_table checks it, the docs list it.
TREE_RANGES: dict[str, tuple] = {
    "shape": SHAPES, "base_size": (0.0, 0.95), "scale": (0.01, 200.0), "scale_v": (0.0, 100.0),
    "ratio": (1e-4, 0.5), "ratio_power": (0.0, 5.0), "flare": (0.0, 10.0),
    "attraction_up": (-5.0, 5.0), "leaves": (1, 10_000_000), "pairs": (1, 100),
    "twig_length": (1e-3, 10.0), "twig_length_v": (0.0, 0.9), "twig_thickness": (1e-4, 1.0),
    "twig_down_angle": (0.0, 180.0), "twig_down_angle_v": (0.0, 180.0),
    "twig_start": (0.0, 0.95), "twig_up": (0.0, 5.0), "leaf_scale": (0.01, 100.0),
    "min_radius": (1e-5, 1.0), "elevation": (-90.0, 90.0), "azimuth": (-360.0, 360.0),
}
LEVEL_RANGES: dict[str, tuple] = {
    "length": (1e-3, 10.0), "length_v": (0.0, 10.0), "taper": (0.0, 1.0),
    "curve_res": (1, 64), "curve": (-360.0, 360.0), "curve_back": (-360.0, 360.0),
    "curve_v": (0.0, 360.0), "seg_splits": (0.0, 2.0), "split_angle": (0.0, 180.0),
    "split_angle_v": (0.0, 180.0), "down_angle": (0.0, 180.0),
    "down_angle_v": (-180.0, 180.0), "rotate": (-360.0, 360.0), "rotate_v": (0.0, 360.0),
    "branches": (0, 1000), "whorl": (1, 12),
}
#: Levels a preset may have (level 0 the trunk; the twigs grow on the last).
MAX_LEVELS = 6


def _checked(key: str, value: object, allowed: tuple, default: object, source: str) -> object:
    from leafwind.errors import MotionError

    if isinstance(allowed[0], str):
        if value not in allowed:
            raise MotionError(param=f"{source}{key}", value=value,
                              allowed="one of " + ", ".join(map(repr, allowed)))
        return value
    whole = isinstance(default, int) and not isinstance(default, bool)
    ok_type = isinstance(value, int) if whole else isinstance(value, int | float)
    if not ok_type or isinstance(value, bool):
        raise MotionError(param=f"{source}{key}", value=value,
                          allowed="an integer" if whole else "a number")
    lo, hi = allowed
    if not (lo <= value <= hi):  # also refuses NaN
        raise MotionError(param=f"{source}{key}", value=value, allowed=f"in [{lo:g}, {hi:g}]")
    return value if whole else float(value)


def params_from_table(data: dict, *, source: str = "preset.") -> TreeParams:
    """A :class:`TreeParams` from a preset's TOML table, every key checked against
    :data:`TREE_RANGES` and :data:`LEVEL_RANGES` (unknown keys are errors).

    ``source`` prefixes the key in errors' ``param`` (``preset.level[1].taper``)."""
    from dataclasses import fields

    from leafwind.errors import MotionError

    defaults = {f.name: f.default for f in fields(TreeParams)}
    level_defaults = {f.name: f.default for f in fields(StemLevel)}
    data = dict(data)
    levels = data.pop("level", None)
    if not isinstance(levels, list) or not 1 <= len(levels) <= MAX_LEVELS or not all(
            isinstance(lv, dict) for lv in levels):
        raise MotionError(param=f"{source}level", allowed=f"1 to {MAX_LEVELS} [[level]] "
                          "tables (level 0 is the trunk)")
    out: dict[str, object] = {}
    for k, v in data.items():
        if k == "description":
            if not isinstance(v, str):
                raise MotionError(param=f"{source}{k}", value=v, allowed="a string")
            out[k] = v
        elif k == "base":
            if not (isinstance(v, list) and len(v) == 3 and all(
                    isinstance(x, int | float) and not isinstance(x, bool) and abs(x) <= 1e4
                    for x in v)):
                raise MotionError(param=f"{source}{k}", value=v,
                                  allowed="3 numbers within ±10^4 m")
            out[k] = tuple(float(x) for x in v)
        elif k in TREE_RANGES:
            out[k] = _checked(k, v, TREE_RANGES[k], defaults[k], source)
        else:
            allowed = sorted([*TREE_RANGES, "base", "description", "level"])
            raise MotionError(param=f"{source}{k}", allowed="one of " + ", ".join(allowed))
    stems = []
    for i, lv in enumerate(levels):
        one = {}
        for k, v in lv.items():
            if k not in LEVEL_RANGES:
                raise MotionError(param=f"{source}level[{i}].{k}",
                                  allowed="one of " + ", ".join(sorted(LEVEL_RANGES)))
            one[k] = _checked(k, v, LEVEL_RANGES[k], level_defaults[k], f"{source}level[{i}].")
        stems.append(StemLevel(**one))
    params = TreeParams(levels=tuple(stems), **out)
    bound = structure_bound(params)
    if bound > TREE_STRUCTURE_MAX:
        raise MotionError(param=source.rstrip("."), value=f"up to {bound:,} structural branches",
                          allowed=f"at most {TREE_STRUCTURE_MAX:,} (fewer branches or "
                          "curve_res per level)")
    return params


def structure_bound(p: TreeParams) -> int:
    """An upper bound of the structural branches (segments) a preset grows: every level's
    ``curve_res`` times the stems it can have (``branches`` of every level above, each
    formula's factor at most 1), forks counted as ``(1 + seg_splits)`` more stems per
    segment boundary."""
    stems, total = 1.0, 0.0
    for n, lv in enumerate(p.levels):
        if n > 0:
            stems *= lv.branches
        forks = (1.0 + lv.seg_splits) ** max(0, lv.curve_res - 1)
        stems *= forks
        total += stems * lv.curve_res
    return math.ceil(total)


def load_preset_file(path: str | os.PathLike[str]) -> TreeParams:
    """A preset of your own: a TOML file like those in ``leafwind/data/trees``."""
    import tomllib

    from leafwind._inputs import read_input_text
    from leafwind.errors import MotionError

    text = read_input_text(path, "tree", param="preset", error=MotionError)
    shown = os.fspath(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MotionError(f"tree preset file {shown!r} is not valid TOML: {exc}",
                          param="preset", value=shown) from None
    return params_from_table(data)


def resolve_preset(preset: str | os.PathLike[str]) -> TreeParams:
    """A built-in preset by name, or a ``.toml`` preset file."""
    from leafwind._validate import check_choice
    from leafwind.errors import MotionError

    if isinstance(preset, os.PathLike) or (isinstance(preset, str)
                                           and preset.lower().endswith(".toml")):
        return load_preset_file(preset)
    check_choice("preset", preset, preset_names(), error=MotionError)
    return load_preset(preset)


def load_preset(name: str) -> TreeParams:
    """The named preset's parameters."""
    import tomllib

    text = _preset_dir().joinpath(f"{name}.toml").read_text("utf-8")
    return params_from_table(tomllib.loads(text))
