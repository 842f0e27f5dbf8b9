"""Compiled kernels for the hot loops, with pure-numpy fallbacks that give the same bytes.

numba compiles them where it is installed (a core dependency); where it cannot be
imported, or ``LEAFWIND_NO_JIT=1`` is set, the numpy versions run instead. Both perform
the same floating-point operations in the same order (no fast-math, no fused
multiply-add), so a seed gives the same bytes on either path; a test checks that.
"""

from __future__ import annotations

import numpy as np

from leafwind._jit import JIT_OPTIONS, LazyKernel

__all__ = ["have_jit", "mpd_refine", "mpd_refine_numpy"]

# Fine MPD levels run block by block over slices of about this many bytes, so that the
# passes per level stay in cache instead of streaming the whole array each time.
_BLOCK_BYTES = 1 << 20
_JIT_BLOCK = 1 << 14  # samples per block in the compiled kernel (L2-sized)
_JIT_MIN_SAMPLES = 1 << 18


def mpd_refine_numpy(x: np.ndarray, twice_std: np.ndarray, n_levels: int) -> None:
    """Refine ``x`` in place from its endpoints: every level's midpoints.

    ``x`` (B, 2**n_levels + 1) holds X(0), X(1) at its ends and standard normal draws in
    every other slot; the slot of a midpoint at level n becomes
    ``((z · 2σ_n + left) + right) · 0.5`` = mean of the ends + σ_n z (eqs. 2, 3, 8).
    """
    dt = x.dtype
    n = 1 << n_levels
    batch = x.shape[0]

    def levels(block: np.ndarray, first_step: int) -> None:
        step = first_step
        while step >= 2:
            half = step >> 1
            level = n_levels - (step.bit_length() - 1) + 1
            mid = block[:, half::step]
            mid *= dt.type(twice_std[level])
            mid += block[:, : -1 : step]
            mid += block[:, step::step]
            mid *= dt.type(0.5)
            step = half

    row_bytes = (n + 1) * dt.itemsize
    if row_bytes <= _BLOCK_BYTES:
        rows = max(1, _BLOCK_BYTES // row_bytes)
        for r0 in range(0, batch, rows):
            levels(x[r0 : r0 + rows], n)
        return
    width = max(2, 1 << (int(_BLOCK_BYTES // dt.itemsize).bit_length() - 1))
    step = n
    while step > width:
        half = step >> 1
        level = n_levels - (step.bit_length() - 1) + 1
        mid = x[:, half::step]
        mid *= dt.type(twice_std[level])
        mid += x[:, : -1 : step]
        mid += x[:, step::step]
        mid *= dt.type(0.5)
        step = half
    for r in range(batch):
        row = x[r : r + 1]
        for c0 in range(0, n, step):
            levels(row[:, c0 : c0 + step + 1], step)


def _mpd_refine_jit(x, twice_std, block):  # pragma: no cover - compiled by numba
    b, m = x.shape
    n = m - 1
    half_c = x.dtype.type(0.5)
    for r in range(b):
        row = x[r]
        step = n
        level = 1
        # Coarse levels over the whole row, while segments are longer than a block.
        while step > block and step >= 2:
            half = step >> 1
            s = x.dtype.type(twice_std[level])
            for i in range(half, n, step):
                row[i] = ((row[i] * s + row[i - half]) + row[i + half]) * half_c
            step = half
            level += 1
        top = level
        # Then every finer level one cache-sized block at a time; the last two levels
        # in a single sequential sweep over groups of four intervals.
        for c0 in range(0, n, step):
            st = step
            lv = top
            while st > 8:
                half = st >> 1
                s = x.dtype.type(twice_std[lv])
                for i in range(c0 + half, c0 + step, st):
                    row[i] = ((row[i] * s + row[i - half]) + row[i + half]) * half_c
                st = half
                lv += 1
            if st == 8:
                s1 = x.dtype.type(twice_std[lv])
                s2 = x.dtype.type(twice_std[lv + 1])
                s3 = x.dtype.type(twice_std[lv + 2])
                for i in range(c0, c0 + step, 8):
                    a = row[i]
                    e = row[i + 8]
                    c4 = ((row[i + 4] * s1 + a) + e) * half_c
                    c2 = ((row[i + 2] * s2 + a) + c4) * half_c
                    c6 = ((row[i + 6] * s2 + c4) + e) * half_c
                    row[i + 1] = ((row[i + 1] * s3 + a) + c2) * half_c
                    row[i + 2] = c2
                    row[i + 3] = ((row[i + 3] * s3 + c2) + c4) * half_c
                    row[i + 4] = c4
                    row[i + 5] = ((row[i + 5] * s3 + c4) + c6) * half_c
                    row[i + 6] = c6
                    row[i + 7] = ((row[i + 7] * s3 + c6) + e) * half_c
            elif st == 4:
                s1 = x.dtype.type(twice_std[lv])
                s2 = x.dtype.type(twice_std[lv + 1])
                for i in range(c0, c0 + step, 4):
                    a = row[i]
                    e = row[i + 4]
                    c = ((row[i + 2] * s1 + a) + e) * half_c
                    row[i + 2] = c
                    row[i + 1] = ((row[i + 1] * s2 + a) + c) * half_c
                    row[i + 3] = ((row[i + 3] * s2 + c) + e) * half_c
            elif st == 2:
                s = x.dtype.type(twice_std[lv])
                for i in range(c0 + 1, c0 + step, 2):
                    row[i] = ((row[i] * s + row[i - 1]) + row[i + 1]) * half_c


_KERNEL = LazyKernel(lambda numba: numba.njit(**JIT_OPTIONS)(_mpd_refine_jit))


def have_jit() -> bool:
    """Whether the compiled kernels are in use (numba imported lazily, on first use)."""
    return _KERNEL.get() is not None


def mpd_refine(x: np.ndarray, twice_std: np.ndarray, n_levels: int, *,
               jit: bool | None = None) -> None:
    """:func:`mpd_refine_numpy`, compiled when numba is available (``jit=False`` forces numpy)."""
    # Small requests are not worth numba's import (about half a second per process): both
    # paths give the same bytes, so the choice is only about speed.
    if jit is None and x.size < _JIT_MIN_SAMPLES and not _KERNEL.loaded:
        jit = False
    if jit is not False and have_jit():
        _KERNEL.get()(x, np.asarray(twice_std, dtype=np.float64), _JIT_BLOCK)
    else:
        mpd_refine_numpy(x, twice_std, n_levels)
