"""Keyframe maths for baked animation: quaternion sign continuity, slerp, key reduction.

glTF's LINEAR interpolation is a lerp for translations and scales and a slerp for
rotations (glTF 2.0 §3.11.3). ``q`` and ``−q`` are the same rotation but slerp between
keys of opposite hemispheres takes the long way round, so :func:`quat_continuous` picks
each key's sign to agree with the previous one.

:func:`reduce_keys` drops the keys that the interpolation of the kept neighbours
reproduces: a key is dropped only if every dropped key of its segment is reproduced within
``tol`` (translation and scale: the largest component difference; rotation: the angle
between the rotations, radians). The first and last keys are always kept. It is greedy
(each segment as long as it can be), in lockstep over many channels at once, so a canopy
of thousands of channels costs one numpy pass per key.

Arrays: ``times (T,)``, values ``(C, T, k)`` for C channels of T keys with k components.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind.errors import ExportError

__all__ = ["quat_angle", "quat_continuous", "quat_slerp", "reduce_keys", "reduce_keys_shared",
           "sample_linear"]

MAX_SPAN = 512  # longest segment considered, keys (bounds the work per pass)


def quat_continuous(q: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions ``(..., T, 4)`` with signs chosen so consecutive keys have dot ≥ 0.

    The first key keeps its sign; key k is negated when its dot product with the (already
    fixed) key k − 1 is negative.
    """
    a = np.array(q, dtype=np.float64)
    if a.shape[-1:] != (4,) or a.ndim < 2:
        raise ExportError(param="quaternions", value=f"shape {a.shape}",
                          allowed="of shape (..., T, 4)")
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    # Sign flips between neighbours, accumulated: key k's sign is the product of all flips
    # up to k (a flip of an unflipped pair is decided on the original values, the same).
    dots = np.sum(a[..., 1:, :] * a[..., :-1, :], axis=-1)
    flips = np.where(dots < 0, -1.0, 1.0)
    sign = np.concatenate([np.ones((*a.shape[:-2], 1)), np.cumprod(flips, axis=-1)], axis=-1)
    return a * sign[..., None]


def quat_slerp(q0: ArrayLike, q1: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
    """Spherical linear interpolation from ``q0`` to ``q1`` at ``u`` in [0, 1] (broadcast).

    Exactly the glTF LINEAR rotation interpolation: no sign flip is made here (the keys
    are expected continuous); nearly equal keys fall back to a normalised lerp.
    """
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    t = np.asarray(u, dtype=np.float64)[..., None]
    theta = _half_angle(a, b)[..., None]
    s = np.sin(theta)
    small = s < 1e-9
    safe = np.where(small, 1.0, s)
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    w1 = np.where(small, t, np.sin(t * theta) / safe)
    out = w0 * a + w1 * b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def _half_angle(a: NDArray, b: NDArray) -> NDArray:
    # The angle between unit 4-vectors, as 2·atan2(|a − b|, |a + b|): accurate near 0,
    # where arccos of the dot product loses half the digits.
    return 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def quat_angle(q0: ArrayLike, q1: ArrayLike) -> NDArray[np.float64]:
    """Angle of the rotation between unit quaternions (either sign), radians."""
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return 2.0 * _half_angle(a, sign * b)


def sample_linear(times: ArrayLike, values: ArrayLike, t: ArrayLike, *,
                  rotation: bool = False) -> NDArray[np.float64]:
    """Evaluate one LINEAR glTF sampler at times ``t`` (clamped to the key range).

    Parameters
    ----------
    times : array_like of shape (K,)
        Key times, strictly increasing.
    values : array_like of shape (K, k)
    t : array_like of shape (M,)
    rotation : bool
        Slerp (quaternions) instead of lerp.

    Returns
    -------
    ndarray of shape (M, k)
    """
    tk = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    tt = np.clip(np.asarray(t, dtype=np.float64), tk[0], tk[-1])
    if tk.size == 1:
        return np.repeat(v[:1], tt.size, axis=0)
    i = np.clip(np.searchsorted(tk, tt, side="right") - 1, 0, tk.size - 2)
    u = (tt - tk[i]) / (tk[i + 1] - tk[i])
    if rotation:
        return quat_slerp(v[i], v[i + 1], u)
    return v[i] + u[:, None] * (v[i + 1] - v[i])


def _kernels() -> dict | None:
    from leafwind.export._key_kernels import get_key_kernels

    return get_key_kernels()


def _segment_error(times: NDArray, values: NDArray, start: NDArray, end: NDArray,
                   rotation: bool) -> NDArray:
    """Largest error over the inner keys of segment [start, end] of each channel, (C,)."""
    width = int((end - start).max()) - 1
    if width <= 0:
        return np.zeros(start.shape)
    c = np.arange(start.size)[:, None]
    k = start[:, None] + 1 + np.arange(width)[None, :]          # (C, W) inner key indices
    inside = k < end[:, None]
    k = np.minimum(k, end[:, None])
    t0, t1 = times[start][:, None], times[end][:, None]
    u = (times[k] - t0) / (t1 - t0)
    v0, v1 = values[c[:, 0], start][:, None], values[c[:, 0], end][:, None]
    truth = values[c, k]
    if rotation:
        err = quat_angle(quat_slerp(v0, v1, u), truth)
    else:
        err = np.abs(v0 + u[..., None] * (v1 - v0) - truth).max(axis=-1)
    return np.where(inside, err, 0.0).max(axis=1)


def reduce_keys(times: ArrayLike, values: ArrayLike, tol: ArrayLike, *,
                rotation: bool = False, jit: bool | None = None) -> list[NDArray[np.intp]]:
    """Indices of the keys to keep for each of ``C`` channels.

    Parameters
    ----------
    times : array_like of shape (T,)
        Key times, strictly increasing.
    values : array_like of shape (C, T, k)
        Key values (quaternions: continuous in sign, see :func:`quat_continuous`).
    tol : float or array_like of shape (C,)
        Largest allowed error at a dropped key: component difference (translation, scale)
        or angle in radians (rotation), ≥ 0.
    rotation : bool
        The channels are quaternions, interpolated by slerp.
    jit : bool, optional
        False: the numpy path (the reference), else the compiled greedy where numba is
        (:mod:`leafwind.export._key_kernels`: the same segments, the same errors, each
        segment's test stopped at its first key past the tolerance).

    Returns
    -------
    list of C ndarrays of int
        Increasing key indices, always including 0 and T − 1.
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 3 or v.shape[1] != t.size:
        raise ExportError(param="values", value=f"shape {v.shape}",
                          allowed=f"of shape (C, {t.size}, k)")
    if rotation and v.shape[2] != 4:
        raise ExportError(param="values", value=f"shape {v.shape}",
                          allowed=f"quaternions of shape (C, {t.size}, 4) with rotation=True")
    n_ch, n = v.shape[0], t.size
    eps = np.broadcast_to(np.asarray(tol, dtype=np.float64), (n_ch,))
    if np.any(~(eps >= 0)):
        raise ExportError(param="tolerance", value=float(eps.min()), allowed="≥ 0")
    if n <= 2:
        return [np.arange(n, dtype=np.intp) for _ in range(n_ch)]
    kern = None if jit is False else _kernels()
    if kern is not None:
        out = np.empty((n_ch, n), dtype=np.int64)
        counts = np.empty(n_ch, dtype=np.int64)
        kern["reduce"](np.ascontiguousarray(t), np.ascontiguousarray(v),
                       np.ascontiguousarray(eps), bool(rotation), MAX_SPAN, out, counts)
        return [out[c, :counts[c]].astype(np.intp) for c in range(n_ch)]
    kept: list[list[int]] = [[0] for _ in range(n_ch)]
    start = np.zeros(n_ch, dtype=np.intp)
    end = np.full(n_ch, 2, dtype=np.intp)   # candidate end of each channel's segment
    active = np.ones(n_ch, dtype=bool)
    while np.any(active):
        idx = np.flatnonzero(active)
        ok = _segment_error(t, v[idx], start[idx], end[idx], rotation) <= eps[idx]
        ok &= (end[idx] - start[idx]) <= MAX_SPAN
        grow, stop = idx[ok], idx[~ok]
        # A failed candidate: keep end − 1 and start the next segment there.
        for ch in stop:
            kept[ch].append(int(end[ch] - 1))
        start[stop] = end[stop] - 1
        end[stop] = start[stop] + 2
        end[grow] += 1
        # end == n: [start, n − 1] is verified (or is a single step), so keep the last key.
        finished = active & (end >= n)
        for ch in np.flatnonzero(finished):
            kept[ch].append(n - 1)
        active &= ~finished
    return [np.asarray(sorted(set(k)), dtype=np.intp) for k in kept]


def reduce_keys_shared(times: ArrayLike, tracks: list[tuple[ArrayLike, ArrayLike, bool]], *,
                       max_span: int = MAX_SPAN, jit: bool | None = None) -> NDArray[np.intp]:
    """One set of key indices that serves every channel of ``tracks`` at once.

    For formats whose channels share their key times (a USD array attribute holds every
    instance at each time sample): a key is dropped only when, on every channel of every
    track, the interpolation of the kept neighbours reproduces it within that channel's
    tolerance. Greedy, as :func:`reduce_keys`.

    Parameters
    ----------
    times : array_like of shape (T,)
    tracks : list of (values, tol, rotation)
        ``values`` of shape (C, T, k) (quaternions continuous in sign), ``tol`` a float or
        (C,) array ≥ 0, ``rotation`` whether they are slerped quaternions.
    max_span : int
        Longest segment, keys (≥ 2).
    jit : bool, optional
        False: the numpy path (the reference), else each segment tested by a compiled
        pass that stops at the first key past a tolerance (as :func:`reduce_keys`).

    Returns
    -------
    ndarray of int
        Increasing key indices, always including 0 and T − 1.
    """
    t = np.asarray(times, dtype=np.float64)
    n = t.size
    prepared = []
    for values, tol, rotation in tracks:
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 3 or v.shape[1] != n or (rotation and v.shape[2] != 4):
            raise ExportError(f"values must have shape (C, {n}, k), k = 4 for rotations, "
                              f"got {v.shape}")
        eps = np.broadcast_to(np.asarray(tol, dtype=np.float64), (v.shape[0],))
        if np.any(~(eps >= 0)):
            raise ExportError(f"tolerance must be ≥ 0, got {eps.min()}")
        prepared.append((v, eps, bool(rotation)))
    if n <= 2:
        return np.arange(n, dtype=np.intp)
    kern = None if jit is False else _kernels()
    if kern is not None:
        t = np.ascontiguousarray(t)
        prepared = [(np.ascontiguousarray(v), np.ascontiguousarray(eps), rot)
                    for v, eps, rot in prepared]

        def holds(start: int, end: int) -> bool:
            return all(kern["all_ok"](t, v, eps, rot, start, end) for v, eps, rot in prepared)
    else:
        def holds(start: int, end: int) -> bool:
            return all(np.all(_segment_error(t, v, np.full(v.shape[0], start),
                                             np.full(v.shape[0], end), rot) <= eps)
                       for v, eps, rot in prepared)
    kept = [0]
    start, end = 0, 2
    while end < n:
        ok = end - start <= max_span and holds(start, end)
        if ok:
            end += 1
        else:
            kept.append(end - 1)
            start, end = end - 1, end + 1
    kept.append(n - 1)
    return np.asarray(sorted(set(kept)), dtype=np.intp)
