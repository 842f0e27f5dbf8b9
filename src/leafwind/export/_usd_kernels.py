"""The USD export's per-sample arrays: compiled kernels (numba) and their numpy reference.

A ``UsdGeomPointInstancer`` stores one array per attribute per time sample, so a window
of keys is turned into time-major float32 rows ``(K, m, k)`` that go to USD one call per
sample: positions, orientations (x, y, z, w, signs continuous over time), scales, the
forward-difference velocities and angular velocities to the next sample, and the extent.

:func:`instance_rows` is the one definition: compiled where numba is (one pass per
instance-key), else the numpy expression of the same maths; the two agree to float
rounding (a test checks them against each other). The compiled leaf and branch passes
(:func:`_track_instances`, :func:`_frame_instances`) take what the pose kernels give
(the glTF export's one-pass leaf tracks, ``WorldPoseEngine.lamina_tracks_into``, and the
branch frames) and are checked against ``leafwind.export.usd._leaf_samples(jit=False)``.

References
----------
Pixar, *UsdGeomPointInstancer* (instance transform: scale, then orientation, then
position; velocities and angular velocities extrapolate from the sample at or before
the time).
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray

from leafwind._jit import JIT_OPTIONS, LazyKernel
from leafwind.motion._kernels import _quat  # rebound to its compiled form by _build

__all__ = ["get_usd_kernels", "in_threads", "instance_rows", "reused", "split"]


def reused(pool: dict, key: object, shape: tuple[int, ...],
           dtype: type = np.float64) -> NDArray:
    """``pool[key]`` if it is an array of ``shape`` and ``dtype``, else a new empty one
    stored there: a bake's temporaries kept from one window (or call) to the next of the
    same size, rather than fresh pages each time."""
    arr = pool.get(key)
    if arr is None or arr.shape != shape or arr.dtype != dtype:
        arr = pool[key] = np.empty(shape, dtype)
    return arr


def _qmul_pos(ax, ay, az, aw, bx, by, bz, bw):  # pragma: no cover - compiled by numba
    """The Hamilton product ``a ⊗ b`` of (x, y, z, w) quaternions, with w ≥ 0."""
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    w = aw * bw - ax * bx - ay * by - az * bz
    if w < 0.0:
        return -x, -y, -z, -w
    return x, y, z, w


def _track_instances(lam_t, lam_r, pet_r, pet_s, att, bidx, bw, scale, prev, has_prev,
                     i0, i1, lo, n_all, fo, pos, quat, scl):  # pragma: no cover - numba
    """Instances of leaves ``lo + i`` for ``i0 ≤ i < i1`` from their leaf-frame tracks
    (rows ``i`` of ``lam_t`` (n, nt, 3), ``lam_r`` (n, nt, 4), ``pet_r`` (n, nt, 4),
    ``pet_s`` (n, nt, 3): the glTF export's one-pass kernel, ``_lamina_tracks``), placed
    by ``base = branch · attachment`` (``att`` (L, 12) rows 0-2, ``bidx`` (L,), ``bw``
    (B, nt, 12), the pose kernels' own inputs, multiplied as :func:`_leaves` does):
    the lamina at ``base · lam_t`` turned ``q(base) ⊗ lam_r``, the petiole at the base
    turned ``q(base) ⊗ pet_r`` (w ≥ 0 each, then signs continuous from ``prev`` where
    ``has_prev``, else from the first key). Laminae at rows ``lo + i``, petioles at
    ``n_all + lo + i``, key ``f`` at ``fo + f`` of ``pos``, ``scl`` (2 n_all, fo + nt, 3)
    and ``quat`` (2 n_all, fo + nt, 4).
    """
    nt = lam_t.shape[1]
    for i in range(i0, i1):
        g = lo + i
        a00, a01, a02, a03 = att[g, 0], att[g, 1], att[g, 2], att[g, 3]
        a10, a11, a12, a13 = att[g, 4], att[g, 5], att[g, 6], att[g, 7]
        a20, a21, a22, a23 = att[g, 8], att[g, 9], att[g, 10], att[g, 11]
        bb = bw[bidx[g]]
        s = scale[g]
        rl, rp = g, n_all + g
        lx = ly = lz = lw = px = py = pz = pw = 0.0
        if has_prev:
            lx, ly, lz, lw = prev[rl, 0], prev[rl, 1], prev[rl, 2], prev[rl, 3]
            px, py, pz, pw = prev[rp, 0], prev[rp, 1], prev[rp, 2], prev[rp, 3]
        for f in range(nt):
            q = bb[f]
            # base = branch · attachment, row by row
            b00 = q[0] * a00 + q[1] * a10 + q[2] * a20
            b01 = q[0] * a01 + q[1] * a11 + q[2] * a21
            b02 = q[0] * a02 + q[1] * a12 + q[2] * a22
            b03 = q[0] * a03 + q[1] * a13 + q[2] * a23 + q[3]
            b10 = q[4] * a00 + q[5] * a10 + q[6] * a20
            b11 = q[4] * a01 + q[5] * a11 + q[6] * a21
            b12 = q[4] * a02 + q[5] * a12 + q[6] * a22
            b13 = q[4] * a03 + q[5] * a13 + q[6] * a23 + q[7]
            b20 = q[8] * a00 + q[9] * a10 + q[10] * a20
            b21 = q[8] * a01 + q[9] * a11 + q[10] * a21
            b22 = q[8] * a02 + q[9] * a12 + q[10] * a22
            b23 = q[8] * a03 + q[9] * a13 + q[10] * a23 + q[11]
            tx, ty, tz = lam_t[i, f, 0], lam_t[i, f, 1], lam_t[i, f, 2]
            pos[rl, fo + f, 0] = b00 * tx + b01 * ty + b02 * tz + b03
            pos[rl, fo + f, 1] = b10 * tx + b11 * ty + b12 * tz + b13
            pos[rl, fo + f, 2] = b20 * tx + b21 * ty + b22 * tz + b23
            pos[rp, fo + f, 0], pos[rp, fo + f, 1], pos[rp, fo + f, 2] = b03, b13, b23
            x, y, z, w = _quat(b00, b01, b02, b10, b11, b12, b20, b21, b22)
            for part in range(2):
                if part == 0:
                    cx, cy, cz, cw = lam_r[i, f, 0], lam_r[i, f, 1], lam_r[i, f, 2], lam_r[i, f, 3]
                    ox, oy, oz, ow = lx, ly, lz, lw
                else:
                    cx, cy, cz, cw = pet_r[i, f, 0], pet_r[i, f, 1], pet_r[i, f, 2], pet_r[i, f, 3]
                    ox, oy, oz, ow = px, py, pz, pw
                ux, uy, uz, uw = _qmul_pos(x, y, z, w, cx, cy, cz, cw)
                if (f > 0 or has_prev) and ux * ox + uy * oy + uz * oz + uw * ow < 0.0:
                    ux, uy, uz, uw = -ux, -uy, -uz, -uw
                r = rl if part == 0 else rp
                qo = quat[r, fo + f]
                qo[0], qo[1], qo[2], qo[3] = ux, uy, uz, uw
                if part == 0:
                    lx, ly, lz, lw = ux, uy, uz, uw
                else:
                    px, py, pz, pw = ux, uy, uz, uw
            scl[rl, fo + f, 0], scl[rl, fo + f, 1], scl[rl, fo + f, 2] = s, s, s
            for c in range(3):
                scl[rp, fo + f, c] = pet_s[i, f, c]


def _frame_instances(frames, prev, has_prev, pos, quat):  # pragma: no cover - numba
    """Translations (m, nt, 3) and rotations (m, nt, 4; signs continuous as above) of
    frames given as their rows 0-2, (m, nt, 12)."""
    m, nt = frames.shape[0], frames.shape[1]
    for r in range(m):
        px = py = pz = pw = 0.0
        if has_prev:
            px, py, pz, pw = prev[r, 0], prev[r, 1], prev[r, 2], prev[r, 3]
        for f in range(nt):
            a = frames[r, f]
            pos[r, f, 0], pos[r, f, 1], pos[r, f, 2] = a[3], a[7], a[11]
            x, y, z, w = _quat(a[0], a[1], a[2], a[4], a[5], a[6], a[8], a[9], a[10])
            if (f > 0 or has_prev) and x * px + y * py + z * pz + w * pw < 0.0:
                x, y, z, w = -x, -y, -z, -w
            quat[r, f, 0], quat[r, f, 1], quat[r, f, 2], quat[r, f, 3] = x, y, z, w
            px, py, pz, pw = x, y, z, w


def _instance_rows(pos, quat, scl, times, center, half, vel, i0, i1, p_out, q_out,
                   s_out, v_out, w_out, box):  # pragma: no cover - compiled by numba
    """See :func:`instance_rows`: instances ``i0 … i1 − 1`` (``scl`` (m, K, 3), or
    (m, 1, 3) for static scales), their extent into ``box`` (K, 2, 3), which holds ±inf
    or an extent to grow. Instances outer, keys inner: the inputs are read in order."""
    nk = pos.shape[1]
    deg = 180.0 / math.pi
    varying = scl.shape[1] == nk
    for i in range(i0, i1):
        for j in range(nk):
            jn = j + 1 if j + 1 < nk else j
            jp = jn - 1
            dt = times[jn] - times[jp]
            js = j if varying else 0
            x, y, z = pos[i, j, 0], pos[i, j, 1], pos[i, j, 2]
            p_out[j, i, 0], p_out[j, i, 1], p_out[j, i, 2] = x, y, z
            for c in range(4):
                q_out[j, i, c] = quat[i, j, c]
            s0, s1, s2 = scl[i, js, 0], scl[i, js, 1], scl[i, js, 2]
            if varying:
                s_out[j, i, 0], s_out[j, i, 1], s_out[j, i, 2] = s0, s1, s2
            # The prototype's box (centre and half sides, scaled), turned with the
            # instance: its centre's offset, then each world axis's half side.
            qx, qy, qz, qw = quat[i, j, 0], quat[i, j, 1], quat[i, j, 2], quat[i, j, 3]
            r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
            r01 = 2.0 * (qx * qy - qz * qw)
            r02 = 2.0 * (qx * qz + qy * qw)
            r10 = 2.0 * (qx * qy + qz * qw)
            r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
            r12 = 2.0 * (qy * qz - qx * qw)
            r20 = 2.0 * (qx * qz - qy * qw)
            r21 = 2.0 * (qy * qz + qx * qw)
            r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
            vx, vy, vz = s0 * center[i, 0], s1 * center[i, 1], s2 * center[i, 2]
            h0, h1, h2 = abs(s0 * half[i, 0]), abs(s1 * half[i, 1]), abs(s2 * half[i, 2])
            spare = 0.02 * (math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
                            + math.sqrt(vx * vx + vy * vy + vz * vz))
            cx = x + r00 * vx + r01 * vy + r02 * vz
            cy = y + r10 * vx + r11 * vy + r12 * vz
            cz = z + r20 * vx + r21 * vy + r22 * vz
            e0 = abs(r00) * h0 + abs(r01) * h1 + abs(r02) * h2 + spare
            e1 = abs(r10) * h0 + abs(r11) * h1 + abs(r12) * h2 + spare
            e2 = abs(r20) * h0 + abs(r21) * h1 + abs(r22) * h2 + spare
            box[j, 0, 0] = min(box[j, 0, 0], cx - e0)
            box[j, 0, 1] = min(box[j, 0, 1], cy - e1)
            box[j, 0, 2] = min(box[j, 0, 2], cz - e2)
            box[j, 1, 0] = max(box[j, 1, 0], cx + e0)
            box[j, 1, 1] = max(box[j, 1, 1], cy + e1)
            box[j, 1, 2] = max(box[j, 1, 2], cz + e2)
            if vel:
                for c in range(3):
                    v_out[j, i, c] = (pos[i, jn, c] - pos[i, jp, c]) / dt
                # d = q1 · conj(q0): the turn from key jp to key jn, world frame.
                ax, ay, az, aw = quat[i, jp, 0], quat[i, jp, 1], quat[i, jp, 2], quat[i, jp, 3]
                bx, by, bz, bw = quat[i, jn, 0], quat[i, jn, 1], quat[i, jn, 2], quat[i, jn, 3]
                dx, dy, dz, dw = _qmul_pos(bx, by, bz, bw, -ax, -ay, -az, aw)
                sn = math.sqrt(dx * dx + dy * dy + dz * dz)
                if sn < 0.125:
                    # The half angle atan2(sn, dw) = asin(sn) (|d| = 1), by its series
                    # (relative error below 1e-10 here): a few products, not a libm call.
                    s2 = sn * sn
                    ratio = 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * (
                        15.0 / 336.0 + s2 * (105.0 / 3456.0))))
                    f = 2.0 * ratio * deg / dt
                else:
                    f = 2.0 * math.atan2(sn, dw) * deg / dt / sn
                w_out[j, i, 0], w_out[j, i, 1], w_out[j, i, 2] = dx * f, dy * f, dz * f


def _build(numba):
    from leafwind.motion import _kernels as motion

    if motion.get_kernels() is None:   # compiles the shared helpers (_quat) first
        return None
    glb = globals()
    glb["_quat"] = motion._quat
    opts = JIT_OPTIONS
    glb["_qmul_pos"] = numba.njit(**opts)(_qmul_pos)
    return {"track_instances": numba.njit(**opts)(_track_instances),
            "frame_instances": numba.njit(**opts)(_frame_instances),
            "instance_rows": numba.njit(**opts)(_instance_rows)}


_KERNELS = LazyKernel(_build)


def get_usd_kernels() -> dict | None:
    """The compiled kernels (compiled on first call), or None without numba / with
    ``LEAFWIND_NO_JIT=1``."""
    return _KERNELS.get()


def instance_rows(pos: NDArray, quat: NDArray, scl: NDArray, times: NDArray,
                  bounds: tuple[NDArray, NDArray], *, velocities: bool,
                  jit: bool | None = None, pool: dict | None = None) -> dict[str, NDArray]:
    """Time-major float32 sample rows of ``m`` instances at ``K`` keys.

    Parameters
    ----------
    pos : ndarray of shape (m, K, 3)
    quat : ndarray of shape (m, K, 4)
        (x, y, z, w), signs continuous along K.
    scl : ndarray of shape (m, K, 3) or (m, 1, 3)
        Scales (the second form: the same at every key, no ``scales`` rows made).
    times : ndarray of shape (K,)
        Strictly increasing.
    bounds : tuple of two ndarrays of shape (m, 3)
        Each instance's prototype's box at unit scale: its centre and half sides.
    velocities : bool
        Also the velocities (m/s) and angular velocities (degrees/s, world frame) from
        each key to the next (the last key repeats the one before).
    jit : bool, optional
        False: the numpy path (the reference).
    pool : dict, optional
        Keeps the compiled path's output arrays for the next call of the same shapes
        (the rows of one call are then overwritten by the next).

    Returns
    -------
    dict
        ``positions`` (K, m, 3), ``orientations`` (K, m, 4), ``scales`` (K, m, 3) or None,
        ``velocities`` / ``angular`` (K, m, 3) or None, float32; ``extent`` (K, 2, 3)
        float32: the boxes of the instances' prototypes, scaled and turned with them, each
        grown by 2 % of its scaled half diagonal plus centre offset, rounded outwards.
        Between samples USD interpolates the extent linearly, while an instance's points
        follow arcs; the spare holds them while an instance turns less than about 23°
        from one sample to the next (an arc leaves its chord by at most 1 − cos(θ/2)
        of its radius).
    """
    m, nk = pos.shape[:2]
    f32 = np.float32
    center, half = (np.asarray(b, dtype=np.float64) for b in bounds)
    varying = scl.shape[1] == nk
    kern = None if jit is False else get_usd_kernels()
    if kern is not None:
        store = {} if pool is None else pool

        def new(name: str, k: int) -> NDArray:
            return reused(store, name, (nk, m, k), f32)

        out = {"positions": new("positions", 3), "orientations": new("orientations", 4),
               "scales": new("scales", 3) if varying else None,
               "velocities": new("velocities", 3) if velocities else None,
               "angular": new("angular", 3) if velocities else None}
        dummy = np.empty((1, 1, 3), f32)
        args = (np.ascontiguousarray(pos, np.float64), np.ascontiguousarray(quat, np.float64),
                np.ascontiguousarray(scl, np.float64), np.ascontiguousarray(times, np.float64),
                np.ascontiguousarray(center), np.ascontiguousarray(half), bool(velocities))
        outs = (out["positions"], out["orientations"],
                dummy if out["scales"] is None else out["scales"],
                dummy if out["velocities"] is None else out["velocities"],
                dummy if out["angular"] is None else out["angular"])
        edges = split(m, m * nk)
        boxes = np.empty((len(edges) - 1, nk, 2, 3))
        boxes[:, :, 0], boxes[:, :, 1] = np.inf, -np.inf
        in_threads(lambda k: kern["instance_rows"](*args, int(edges[k]), int(edges[k + 1]),
                                                   *outs, boxes[k]), len(edges) - 1)
        box = np.concatenate([boxes[:, :, :1].min(axis=0), boxes[:, :, 1:].max(axis=0)], 1)
    else:
        out = _rows_numpy(pos, quat, scl, times, velocities)
        from leafwind.motion import mat_from_quat

        rot = mat_from_quat(quat)[..., :3, :3]                           # (m, K, 3, 3)
        v = scl * center[:, None]                                        # (m, K|1, 3)
        h = np.abs(scl * half[:, None])
        spare = 0.02 * (np.linalg.norm(h, axis=-1) + np.linalg.norm(v, axis=-1))
        p = np.swapaxes(pos + np.einsum("mkab,mkb->mka", rot, np.broadcast_to(v, pos.shape)),
                        0, 1)
        e = np.swapaxes(np.einsum("mkab,mkb->mka", np.abs(rot), np.broadcast_to(h, pos.shape))
                        + spare[..., None], 0, 1)
        box = np.stack([(p - e).min(axis=1), (p + e).max(axis=1)], axis=1)
    out["extent"] = np.nextafter(box.astype(f32), np.array([[-np.inf], [np.inf]], f32))
    return out


#: Instance-keys below which a pass runs in one thread.
_THREAD_MIN = 1 << 15


def split(n: int, work: int) -> NDArray[np.int64]:
    """Edges of the parts ``n`` items are split into for the threads (one part below
    :data:`_THREAD_MIN` of ``work``); the kernels release the GIL."""
    parts = 1 if work < _THREAD_MIN else max(1, min(os.cpu_count() or 1, 8, n))
    return np.linspace(0, n, parts + 1).astype(np.int64)


_POOLS: dict[str, ThreadPoolExecutor] = {}
_POOL_LOCK = threading.Lock()


def in_threads(fn: Callable[[int], object], parts: int, *, pool: str = "rows") -> None:
    """``fn(k)`` for ``k < parts`` on the export's worker threads (inline for one). Pools
    are kept for the process (a bake calls this a few times per window), one per ``pool``
    name: the motion of the next window and the rows of this one run at the same time,
    and in one pool the rows would queue behind the motion."""
    if parts <= 1:
        fn(0)
        return
    with _POOL_LOCK:
        if pool not in _POOLS:
            _POOLS[pool] = ThreadPoolExecutor(min(os.cpu_count() or 1, 8),
                                              thread_name_prefix=f"leafwind-usd-{pool}")
    list(_POOLS[pool].map(fn, range(parts)))


def _rows_numpy(pos: NDArray, quat: NDArray, scl: NDArray, times: NDArray,
                velocities: bool) -> dict[str, NDArray | None]:
    from leafwind.export.usd import _angular_velocity

    nk = pos.shape[1]
    f32 = np.float32
    out: dict[str, NDArray | None] = {
        "positions": np.swapaxes(pos, 0, 1).astype(f32),
        "orientations": np.swapaxes(quat, 0, 1).astype(f32),
        "scales": np.swapaxes(scl, 0, 1).astype(f32) if scl.shape[1] == nk else None,
        "velocities": None, "angular": None}
    if velocities:
        nxt = np.minimum(np.arange(nk) + 1, nk - 1)
        prv = nxt - 1
        dt = (times[nxt] - times[prv])[None, :, None]
        out["velocities"] = np.swapaxes((pos[:, nxt] - pos[:, prv]) / dt, 0, 1).astype(f32)
        ang = _angular_velocity(quat[:, prv], quat[:, nxt], dt)
        out["angular"] = np.swapaxes(ang, 0, 1).astype(f32)
    return out
