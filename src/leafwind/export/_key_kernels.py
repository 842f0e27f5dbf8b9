"""Key reduction, compiled (numba): the greedy of :func:`leafwind.export.keyframes.
reduce_keys` and the segment test of :func:`~leafwind.export.keyframes.reduce_keys_shared`.

The numpy functions stay the definition and the reference: the same segments are tried in
the same order and each inner key's error is the same expression (lerp: the largest
component difference; slerp: ``quat_slerp`` then ``quat_angle``, as ``2·atan2`` of the
chord lengths), evaluated key by key. What changes is the work: numpy evaluates every
inner key of every active channel's segment at each step (``C × span`` per key step,
most of it for channels whose answer is already known), the kernel stops at the first
key past the tolerance. The kept keys are the same (tests compare them on random and
baked tracks); an error within a rounding of the tolerance could in principle be decided
differently, as numpy's and the C library's ``sin`` / ``atan2`` may differ in the last
bit.
"""

from __future__ import annotations

import math

from leafwind._jit import JIT_OPTIONS, LazyKernel

__all__ = ["get_key_kernels"]


def _segment_ok(times, v, c, start, end, eps, rotation):  # pragma: no cover - numba
    """Whether every inner key of ``[start, end]`` of channel ``c`` of ``v`` (C, T, k) is
    reproduced within ``eps`` by the interpolation of the two ends."""
    t0, t1 = times[start], times[end]
    k = v.shape[2]
    theta = s = 0.0
    if rotation:
        dm = dp = 0.0
        for j in range(4):
            a, b = v[c, start, j], v[c, end, j]
            dm += (a - b) * (a - b)
            dp += (a + b) * (a + b)
        theta = 2.0 * math.atan2(math.sqrt(dm), math.sqrt(dp))
        s = math.sin(theta)
    for i in range(start + 1, end):
        u = (times[i] - t0) / (t1 - t0)
        if rotation:
            if s < 1e-9:
                w0, w1 = 1.0 - u, u
            else:
                w0 = math.sin((1.0 - u) * theta) / s
                w1 = math.sin(u * theta) / s
            o0 = w0 * v[c, start, 0] + w1 * v[c, end, 0]
            o1 = w0 * v[c, start, 1] + w1 * v[c, end, 1]
            o2 = w0 * v[c, start, 2] + w1 * v[c, end, 2]
            o3 = w0 * v[c, start, 3] + w1 * v[c, end, 3]
            nrm = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2 + o3 * o3)
            o0, o1, o2, o3 = o0 / nrm, o1 / nrm, o2 / nrm, o3 / nrm
            r0, r1, r2, r3 = v[c, i, 0], v[c, i, 1], v[c, i, 2], v[c, i, 3]
            if o0 * r0 + o1 * r1 + o2 * r2 + o3 * r3 < 0.0:
                r0, r1, r2, r3 = -r0, -r1, -r2, -r3
            dm = ((o0 - r0) * (o0 - r0) + (o1 - r1) * (o1 - r1) + (o2 - r2) * (o2 - r2)
                  + (o3 - r3) * (o3 - r3))
            dp = ((o0 + r0) * (o0 + r0) + (o1 + r1) * (o1 + r1) + (o2 + r2) * (o2 + r2)
                  + (o3 + r3) * (o3 + r3))
            err = 2.0 * (2.0 * math.atan2(math.sqrt(dm), math.sqrt(dp)))
        else:
            # the largest component difference ≤ eps: every one is (a NaN is not)
            for j in range(k):
                a, b = v[c, start, j], v[c, end, j]
                if not abs(a + u * (b - a) - v[c, i, j]) <= eps:
                    return False
            continue
        if not err <= eps:
            return False
    return True


def _reduce(times, v, eps, rotation, max_span, kept, counts):  # pragma: no cover - numba
    """``reduce_keys``' greedy for every channel of ``v`` (C, T, k), T ≥ 3: channel ``c``'s
    kept key indices into ``kept[c, :counts[c]]`` (C, T), increasing."""
    n = times.size
    for c in range(v.shape[0]):
        m = 1
        kept[c, 0] = 0
        start, end = 0, 2
        while True:
            if end - start <= max_span and _segment_ok(times, v, c, start, end, eps[c],
                                                       rotation):
                end += 1
            else:
                kept[c, m] = end - 1
                m += 1
                start = end - 1
                end = start + 2
            if end >= n:
                if kept[c, m - 1] != n - 1:
                    kept[c, m] = n - 1
                    m += 1
                break
        counts[c] = m


def _all_ok(times, v, eps, rotation, start, end):  # pragma: no cover - compiled by numba
    """Whether segment ``[start, end]`` holds for every channel of ``v`` (C, T, k)."""
    for c in range(v.shape[0]):
        if not _segment_ok(times, v, c, start, end, eps[c], rotation):
            return False
    return True


def _build(numba):
    glb = globals()
    opts = JIT_OPTIONS
    glb["_segment_ok"] = numba.njit(**opts)(_segment_ok)
    return {"reduce": numba.njit(**opts)(_reduce), "all_ok": numba.njit(**opts)(_all_ok)}


_KERNELS = LazyKernel(_build)


def get_key_kernels() -> dict | None:
    """The compiled kernels (compiled on first call), or None without numba / with
    ``LEAFWIND_NO_JIT=1``."""
    return _KERNELS.get()
