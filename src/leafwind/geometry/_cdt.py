"""Lawson edge flips to the constrained Delaunay triangulation, with exact predicates.

:func:`delaunay_flip` takes a valid triangulation (counter-clockwise triangles that tile a
region, conforming) and flips every interior, unconstrained edge whose opposite vertex lies
strictly inside the circumcircle of the triangle across it, until none does: the result is
the constrained Delaunay triangulation of the region with the boundary and the constrained
edges fixed (Lawson 1977; Shewchuk's "Lecture Notes on Delaunay Mesh Generation", §2.3-2.5:
a triangulation all of whose unconstrained edges are locally Delaunay is constrained
Delaunay, and each flip strictly raises the lifted surface, so the loop ends).

The in-circle and orientation tests are Shewchuk's: a floating-point determinant with his
static error bound, and, where the bound cannot decide the sign (nearly cocircular points,
such as the four corners of a grid cell), the exact sign from expansion arithmetic
(two-sum / two-product, no fused multiply-add). Exact signs make the result a property of
the input coordinates alone: cocircular quadrilaterals are left as they are, no edge is
flipped back and forth, and the compiled and interpreted paths give the same triangles.

The flip loop is one kernel, compiled with numba where it is available (as in
:mod:`leafwind.noise._kernels`); small meshes run it interpreted, which is faster than
importing numba, and ``LEAFWIND_NO_JIT=1`` always does.

References
----------
C. L. Lawson, "Software for C1 surface interpolation", in Mathematical Software III (1977).
J. R. Shewchuk, "Adaptive precision floating-point arithmetic and fast robust geometric
predicates", Discrete Comput. Geom. 18 (1997) 305-363.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from leafwind._jit import JIT_OPTIONS, LazyKernel

__all__ = ["delaunay_flip", "have_jit", "incircle", "orient2d", "triangle_neighbours"]

_EPS = 2.0**-53
_SPLITTER = 134217729.0  # 2**27 + 1
_CCW_BOUND = (3.0 + 16.0 * _EPS) * _EPS
_ICC_BOUND = (10.0 + 96.0 * _EPS) * _EPS
# Below this many triangles the interpreted loop beats numba's import (about half a second
# per process); above it the compiled kernel is used where numba is available.
_JIT_MIN_TRIANGLES = 400


# --- exact arithmetic (Shewchuk 1997): expansions are float64 arrays, increasing magnitude,
# nonoverlapping, zero components eliminated; the sign is the sign of the last component.

def _two_sum(a, b):
    x = a + b
    bv = x - a
    av = x - bv
    return x, (a - av) + (b - bv)


def _two_diff(a, b):
    x = a - b
    bv = a - x
    av = x + bv
    return x, (a - av) + (bv - b)


def _split(a):
    c = _SPLITTER * a
    big = c - a
    hi = c - big
    return hi, a - hi


def _two_product(a, b):
    x = a * b
    ahi, alo = _split(a)
    bhi, blo = _split(b)
    err = x - ahi * bhi
    err = err - alo * bhi
    err = err - ahi * blo
    return x, alo * blo - err


def _diff_expansion(a, b):
    x, y = _two_diff(a, b)
    if y == 0.0:
        out = np.empty(1)
        out[0] = x
        return out
    out = np.empty(2)
    out[0] = y
    out[1] = x
    return out


def _grow(e, n, b, h):
    """h[:k] = e[:n] + b (grow-expansion, zero-eliminating); returns k."""
    q = b
    k = 0
    for i in range(n):
        q, hh = _two_sum(q, e[i])
        if hh != 0.0:
            h[k] = hh
            k += 1
    if q != 0.0 or k == 0:
        h[k] = q
        k += 1
    return k


def _add(e, f):
    n = e.shape[0]
    m = f.shape[0]
    h = np.empty(n + m + 1)
    g = np.empty(n + m + 1)
    h[:n] = e
    k = n
    for j in range(m):
        k = _grow(h, k, f[j], g)
        h, g = g, h
    return h[:k].copy()


def _scale(e, b):
    n = e.shape[0]
    h = np.empty(2 * n)
    q, hh = _two_product(e[0], b)
    k = 0
    if hh != 0.0:
        h[k] = hh
        k += 1
    for i in range(1, n):
        p1, p0 = _two_product(e[i], b)
        s, hh = _two_sum(q, p0)
        if hh != 0.0:
            h[k] = hh
            k += 1
        q = p1 + s  # fast-two-sum: |p1| >= |s|
        hh = s - (q - p1)
        if hh != 0.0:
            h[k] = hh
            k += 1
    if q != 0.0 or k == 0:
        h[k] = q
        k += 1
    return h[:k].copy()


def _mul(e, f):
    r = _scale(e, f[0])
    for j in range(1, f.shape[0]):
        r = _add(r, _scale(e, f[j]))
    return r


def _sign(e):
    x = e[e.shape[0] - 1]
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _orient_exact(ax, ay, bx, by, cx, cy):
    acx = _diff_expansion(ax, cx)
    acy = _diff_expansion(ay, cy)
    bcx = _diff_expansion(bx, cx)
    bcy = _diff_expansion(by, cy)
    return _sign(_add(_mul(acx, bcy), -_mul(acy, bcx)))


def _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy):
    adx = _diff_expansion(ax, dx)
    ady = _diff_expansion(ay, dy)
    bdx = _diff_expansion(bx, dx)
    bdy = _diff_expansion(by, dy)
    cdx = _diff_expansion(cx, dx)
    cdy = _diff_expansion(cy, dy)
    alift = _add(_mul(adx, adx), _mul(ady, ady))
    blift = _add(_mul(bdx, bdx), _mul(bdy, bdy))
    clift = _add(_mul(cdx, cdx), _mul(cdy, cdy))
    bc = _add(_mul(bdx, cdy), -_mul(cdx, bdy))
    ca = _add(_mul(cdx, ady), -_mul(adx, cdy))
    ab = _add(_mul(adx, bdy), -_mul(bdx, ady))
    return _sign(_add(_add(_mul(alift, bc), _mul(blift, ca)), _mul(clift, ab)))


def _orient(ax, ay, bx, by, cx, cy):
    left = (ax - cx) * (by - cy)
    right = (ay - cy) * (bx - cx)
    det = left - right
    bound = _CCW_BOUND * (abs(left) + abs(right))
    if det > bound or -det > bound:
        return det
    return _orient_exact(ax, ay, bx, by, cx, cy)


def _incircle(ax, ay, bx, by, cx, cy, dx, dy):
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    bdxcdy = bdx * cdy
    cdxbdy = cdx * bdy
    alift = adx * adx + ady * ady
    cdxady = cdx * ady
    adxcdy = adx * cdy
    blift = bdx * bdx + bdy * bdy
    adxbdy = adx * bdy
    bdxady = bdx * ady
    clift = cdx * cdx + cdy * cdy
    det = alift * (bdxcdy - cdxbdy) + blift * (cdxady - adxcdy) + clift * (adxbdy - bdxady)
    perm = ((abs(bdxcdy) + abs(cdxbdy)) * alift + (abs(cdxady) + abs(adxcdy)) * blift
            + (abs(adxbdy) + abs(bdxady)) * clift)
    bound = _ICC_BOUND * perm
    if det > bound or -det > bound:
        return det
    return _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy)


def _other(tri, x, p, q):
    """The position in triangle x of its vertex that is neither p nor q."""
    for k in range(3):
        v = tri[3 * x + k]
        if v != p and v != q:
            return k
    return -1


def _flip_kernel(px, py, tri, nbr, fixed):
    """Lawson flips in place; returns the number of flips.

    ``tri``, ``nbr`` and ``fixed`` are flat, three entries per triangle: ``nbr[3 t + i]``
    is the triangle across the edge opposite vertex ``tri[3 t + i]`` (-1: boundary) and
    ``fixed[3 t + i]`` whether that edge is constrained. Lists serve as well as arrays (the
    interpreted path passes lists, which Python indexes faster).
    """
    n_tri = len(tri) // 3
    cap = 3 * n_tri + 16
    st = np.empty(cap, dtype=np.int64)
    top = 0
    for t in range(n_tri):
        for i in range(3):
            if nbr[3 * t + i] > t and not fixed[3 * t + i]:
                st[top] = 3 * t + i
                top += 1
    flips = 0
    while top > 0:
        top -= 1
        t = st[top] // 3
        i = st[top] - 3 * t
        u = nbr[3 * t + i]
        if u < 0 or fixed[3 * t + i]:
            continue
        i1 = (i + 1) % 3
        i2 = (i + 2) % 3
        a = tri[3 * t + i]
        b = tri[3 * t + i1]
        c = tri[3 * t + i2]
        j = _other(tri, u, b, c)
        j1 = (j + 1) % 3
        j2 = (j + 2) % 3
        d = tri[3 * u + j]
        if _incircle(px[a], py[a], px[b], py[b], px[c], py[c], px[d], py[d]) <= 0.0:
            continue
        if (_orient(px[a], py[a], px[b], py[b], px[d], py[d]) <= 0.0
                or _orient(px[a], py[a], px[d], py[d], px[c], py[c]) <= 0.0):
            continue  # not strictly convex (cannot happen for a valid input)
        n_ab = nbr[3 * t + i2]
        f_ab = fixed[3 * t + i2]
        n_ca = nbr[3 * t + i1]
        f_ca = fixed[3 * t + i1]
        n_bd = nbr[3 * u + j1]
        f_bd = fixed[3 * u + j1]
        n_dc = nbr[3 * u + j2]
        f_dc = fixed[3 * u + j2]
        # t becomes (a, b, d), u becomes (a, d, c); both counter-clockwise.
        tri[3 * t + 0] = a
        tri[3 * t + 1] = b
        tri[3 * t + 2] = d
        nbr[3 * t + 0] = n_bd
        fixed[3 * t + 0] = f_bd
        nbr[3 * t + 1] = u
        fixed[3 * t + 1] = False
        nbr[3 * t + 2] = n_ab
        fixed[3 * t + 2] = f_ab
        tri[3 * u + 0] = a
        tri[3 * u + 1] = d
        tri[3 * u + 2] = c
        nbr[3 * u + 0] = n_dc
        fixed[3 * u + 0] = f_dc
        nbr[3 * u + 1] = n_ca
        fixed[3 * u + 1] = f_ca
        nbr[3 * u + 2] = t
        fixed[3 * u + 2] = False
        if n_bd >= 0:
            nbr[3 * n_bd + _other(tri, n_bd, b, d)] = t
        if n_ca >= 0:
            nbr[3 * n_ca + _other(tri, n_ca, c, a)] = u
        flips += 1
        if top + 4 > st.shape[0]:
            grown = np.empty(2 * st.shape[0], dtype=np.int64)
            grown[:top] = st[:top]
            st = grown
        st[top] = 3 * t
        st[top + 1] = 3 * t + 2
        st[top + 2] = 3 * u
        st[top + 3] = 3 * u + 1
        top += 4
    return flips


_HELPERS = (_two_sum, _two_diff, _split, _two_product, _diff_expansion, _grow, _add, _scale,
            _mul, _sign, _orient_exact, _incircle_exact, _orient, _incircle, _other)


def _build(numba):
    from numba.extending import register_jitable

    for f in _HELPERS:
        register_jitable(f)
    return numba.njit(**JIT_OPTIONS)(_flip_kernel)


_KERNEL = LazyKernel(_build)


def have_jit() -> bool:
    """Whether the compiled flip kernel is available (numba imported on first use)."""
    return _KERNEL.get() is not None


def orient2d(a: NDArray, b: NDArray, c: NDArray) -> float:
    """Positive if a, b, c turn counter-clockwise, negative if clockwise, 0 if collinear
    (the sign is exact)."""
    return float(_orient(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                         float(c[0]), float(c[1])))


def incircle(a: NDArray, b: NDArray, c: NDArray, d: NDArray) -> float:
    """Positive if d lies inside the circle through the counter-clockwise a, b, c, negative
    outside, 0 on it (the sign is exact)."""
    return float(_incircle(float(a[0]), float(a[1]), float(b[0]), float(b[1]),
                           float(c[0]), float(c[1]), float(d[0]), float(d[1])))


def triangle_neighbours(tri: NDArray) -> NDArray[np.int64]:
    """``nbr[t, i]``: the triangle across the edge opposite ``tri[t, i]``, or -1.

    ``tri`` must be consistently oriented (each interior edge used once each way).
    """
    tri = np.asarray(tri, dtype=np.int64)
    n_v = int(tri.max()) + 1 if tri.size else 1
    src = tri[:, [1, 2, 0]].ravel()
    dst = tri[:, [2, 0, 1]].ravel()
    key = src * n_v + dst
    order = np.argsort(key, kind="stable")
    sk = key[order]
    rkey = dst * n_v + src
    pos = np.minimum(np.searchsorted(sk, rkey), len(sk) - 1)
    hit = sk[pos] == rkey
    return np.where(hit, order[pos] // 3, -1).reshape(-1, 3)


def delaunay_flip(
    points: NDArray, triangles: NDArray, fixed: NDArray | None = None, *,
    jit: bool | None = None,
) -> NDArray[np.int64]:
    """The constrained Delaunay triangulation reached from ``triangles`` by edge flips.

    Parameters
    ----------
    points : ndarray of shape (V, 2)
    triangles : ndarray of shape (F, 3)
        Counter-clockwise, conforming, tiling a region (each interior edge shared by two).
    fixed : ndarray of shape (F, 3), bool, optional
        ``fixed[t, i]``: the edge opposite ``triangles[t, i]`` is constrained (never
        flipped). Boundary edges are always kept.
    jit : bool, optional
        Force the compiled (True) or interpreted (False) loop; default by size.

    Returns
    -------
    ndarray of shape (F, 3), int64
        The same vertices, counter-clockwise, tiling the same region, with no flippable
        edge left (every unconstrained interior edge is locally Delaunay).
    """
    tri = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    if len(tri) < 2:
        return tri
    p = np.asarray(points, dtype=np.float64)
    px = np.ascontiguousarray(p[:, 0])
    py = np.ascontiguousarray(p[:, 1])
    nbr = triangle_neighbours(tri)
    fx = (np.zeros(tri.shape, dtype=np.bool_) if fixed is None
          else np.array(fixed, dtype=np.bool_).reshape(tri.shape))
    if jit is None:
        jit = len(tri) >= _JIT_MIN_TRIANGLES
    if jit and have_jit():
        flat = tri.ravel()
        _KERNEL.get()(px, py, flat, nbr.ravel(), fx.ravel())
        return flat.reshape(-1, 3)
    flat = tri.ravel().tolist()
    _flip_kernel(px.tolist(), py.tolist(), flat, nbr.ravel().tolist(), fx.ravel().tolist())
    return np.array(flat, dtype=np.int64).reshape(-1, 3)
