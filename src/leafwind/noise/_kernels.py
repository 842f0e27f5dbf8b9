"""MPD's refinement: a compiled kernel with a pure-numpy fallback that gives the same bytes.

numba compiles it where it is installed (a core dependency); where it cannot be
imported, or ``LEAFWIND_NO_JIT=1`` is set, the numpy version runs instead. Both perform
the same floating-point operations in the same order (no fast-math, no fused
multiply-add), so a seed gives the same bytes on either path; a test checks that.

A row's normals sit in its own slots, in *level order* (a binary heap): for a row of
``n = 2**L`` intervals, slot ``2**(l-1) + k`` holds the normal of level ``l``'s midpoint
``k`` (slot 1: level 1's midpoint, slots 2-3: level 2's, ...); slots 0 and n are X(0)
and X(1). Each level is then two unit-stride loops that vectorise: the midpoints
``((z·2σ_l + left) + right) · 0.5`` into a scratch row, and the interleave of the previous
level's points with them into the next level's row; the last level writes the row itself
(all its normals have been read by then). Drawing the normals in the order they are
consumed is what makes this possible: with each normal at its midpoint's own slot they
are read at stride 2, 4, ... and the sweep does not vectorise (~1.5x slower in float32).
"""

from __future__ import annotations

import numpy as np

from leafwind._jit import JIT_OPTIONS, LazyKernel

__all__ = ["SEGMENT_LEVELS", "have_jit", "mpd_generate", "mpd_levels", "mpd_levels_numpy"]

#: Rows longer than 2**SEGMENT_LEVELS intervals are made one segment of that many
#: intervals at a time, so that a segment's normals are consumed while the generator's
#: writes are still in cache (128 KiB in float32, 256 KiB in float64): first the coarse
#: points (an MPD of L - SEGMENT_LEVELS levels over every 2**SEGMENT_LEVELS-th point),
#: then each segment's interior. Part of what a seed means, like the draw order.
SEGMENT_LEVELS = 15
#: Normals drawn (and consumed) per chunk for batches of short rows; chunks are whole
#: rows, so the stream is the same as one draw of the whole batch.
_CHUNK_SAMPLES = 1 << 16
_JIT_MIN_SAMPLES = 1 << 18


def mpd_levels_numpy(x: np.ndarray, twice_std: np.ndarray) -> None:
    """Refine ``x`` (R, 2**L + 1) in place from its end columns.

    ``x[:, 2**(l-1) + k]`` holds the standard normal of level ``l``'s midpoint ``k``
    (level order); ``twice_std[l]`` is 2σ_l (eq. 8). The midpoint becomes
    ``((z · 2σ_l + left) + right) · 0.5`` = mean of its ends + σ_l z (eqs. 2, 3).
    """
    dt = x.dtype
    n = x.shape[1] - 1
    half = dt.type(0.5)
    src = x[:, [0, n]]
    m, lv = 1, 1
    while m < n:
        mid = x[:, m : 2 * m] * dt.type(twice_std[lv])
        mid += src[:, :-1]
        mid += src[:, 1:]
        mid *= half
        dst = x if 2 * m == n else np.empty((x.shape[0], 2 * m + 1), dtype=dt)
        dst[:, 0::2] = src
        dst[:, 1::2] = mid
        src = dst
        m *= 2
        lv += 1


def _mids(z, m, src, t, s, h):  # pragma: no cover - compiled by numba
    for k in range(m):
        t[k] = ((z[m + k] * s + src[k]) + src[k + 1]) * h


def _interleave(src, t, dst, m):  # pragma: no cover - compiled by numba
    for k in range(m):
        dst[2 * k] = src[k]
        dst[2 * k + 1] = t[k]
    dst[2 * m] = src[m]


def _levels_jit(x, twice_std, a, b, t):  # pragma: no cover - compiled by numba
    rows, width = x.shape
    n = width - 1
    h = x.dtype.type(0.5)
    for r in range(rows):
        row = x[r]
        a[0] = row[0]
        a[1] = row[n]
        src = a
        m = 1
        lv = 1
        while m < n:
            if 2 * m == n:
                dst = row
            elif lv & 1:
                dst = b
            else:
                dst = a
            _mids(row, m, src, t, x.dtype.type(twice_std[lv]), h)
            _interleave(src, t, dst, m)
            src = dst
            m *= 2
            lv += 1


# The plain functions, kept apart from the module globals that _build rebinds: a second
# build (two threads racing on the first call) must compile these, not the dispatchers.
_HELPERS = {"_mids": _mids, "_interleave": _interleave}


def _build(numba):
    # The helpers are compiled first and bound in this module's globals, so that the
    # kernel (typed lazily, on its first call) calls the compiled versions.
    glb = globals()
    for name, fn in _HELPERS.items():
        glb[name] = numba.njit(**JIT_OPTIONS)(fn)
    return numba.njit(**JIT_OPTIONS)(_levels_jit)


_KERNEL = LazyKernel(_build)


def have_jit() -> bool:
    """Whether the compiled kernels are in use (numba imported lazily, on first use)."""
    return _KERNEL.get() is not None


def _use_jit(size: int, jit: bool | None) -> bool:
    # Small requests are not worth numba's import (about half a second per process): both
    # paths give the same bytes, so the choice is only about speed.
    if jit is None and size < _JIT_MIN_SAMPLES and not _KERNEL.loaded:
        return False
    return jit is not False and have_jit()


class _Levels:
    """:func:`mpd_levels_numpy` or the compiled kernel, with its scratch rows."""

    def __init__(self, n: int, dtype: np.dtype, jit: bool) -> None:
        self.kernel = _KERNEL.get() if jit else None
        if self.kernel is not None:  # level 1 needs 2 points even when n = 1
            self.a = np.empty(max(n // 2, 1) + 1, dtype=dtype)
            self.b = np.empty(max(n // 2, 1) + 1, dtype=dtype)
            self.t = np.empty(max(n // 2, 1), dtype=dtype)

    def __call__(self, x: np.ndarray, twice_std: np.ndarray) -> None:
        if self.kernel is not None:
            self.kernel(x, twice_std, self.a, self.b, self.t)
        else:
            mpd_levels_numpy(x, twice_std)


def mpd_levels(x: np.ndarray, twice_std: np.ndarray, *, jit: bool | None = None) -> None:
    """:func:`mpd_levels_numpy`, compiled when numba is available (``jit=False``: numpy)."""
    _Levels(x.shape[1] - 1, x.dtype, _use_jit(x.size, jit))(
        x, np.asarray(twice_std, dtype=np.float64))


def mpd_generate(x: np.ndarray, gen: np.random.Generator, twice_std: np.ndarray,
                 sigma: float, periodic: bool, *, jit: bool | None = None) -> None:
    """Fill ``x`` (B, 2**L + 1) with MPD realisations: the draws and the refinement.

    What a seed means (the draw order). Rows of ``n = 2**L <= 2**SEGMENT_LEVELS``
    intervals: one standard normal per slot, slot after slot, row after row (one stream,
    as if the batch were drawn at once); X(0) = 0 (its normal is unused), X(1) = σ × its
    slot's normal (0 when periodic), and the interior slots hold the midpoints' normals in
    level order (see the module docstring). A longer row: first its coarse grid (every
    ``2**SEGMENT_LEVELS``-th point, ``k`` intervals) takes ``k`` normals for its slots 1
    to ``k`` with the same meaning, then each segment takes ``2**SEGMENT_LEVELS - 1``
    normals for its interior slots, segment after segment. Every normal is drawn into its
    slot of the output shortly before it is used, so the draws are the only pass over
    memory: the refinement reads them from cache.
    """
    dt = x.dtype
    batch, width = x.shape
    n = width - 1
    ts = np.asarray(twice_std, dtype=np.float64)
    use = _use_jit(x.size, jit)

    def ends(part: np.ndarray) -> None:
        part[:, 0] = 0
        if periodic:
            part[:, -1] = 0
        else:
            part[:, -1] *= dt.type(sigma)

    n_levels = n.bit_length() - 1
    if n_levels <= SEGMENT_LEVELS:
        levels = _Levels(n, dt, use)
        rows = max(1, _CHUNK_SAMPLES // width)
        for r0 in range(0, batch, rows):
            part = x[r0 : r0 + rows]
            gen.standard_normal(out=part.reshape(-1), dtype=dt)
            ends(part)
            levels(part, ts)
        return
    seg = 1 << SEGMENT_LEVELS
    top = n_levels - SEGMENT_LEVELS
    k = n >> SEGMENT_LEVELS
    coarse_levels = _Levels(k, dt, use)
    seg_levels = _Levels(seg, dt, use)
    coarse = np.empty((1, k + 1), dtype=dt)
    fine = ts[top:]
    for r in range(batch):
        row = x[r]
        gen.standard_normal(out=coarse[0, 1:], dtype=dt)
        ends(coarse)
        coarse_levels(coarse, ts[: top + 1])
        row[::seg] = coarse[0]
        for j in range(k):
            part = row[j * seg : (j + 1) * seg + 1]
            gen.standard_normal(out=part[1:-1], dtype=dt)
            seg_levels(part.reshape(1, -1), fine)
