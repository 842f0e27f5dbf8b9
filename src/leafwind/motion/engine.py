"""The fast pose path: noise reads as one gather + Horner, matrices entry by entry, in chunks.

Everything here computes exactly what :class:`~leafwind.motion.leaf.ChannelDrive`,
:meth:`~leafwind.motion.leaf.LeafSet.evaluate` and :meth:`~leafwind.motion.hierarchy.Rig.poses`
define, up to float rounding:

- each noise channel's monotone cubic is precomputed once as per-segment power-basis
  coefficients (:func:`leafwind.noise.interp.loop_cubic_coeffs`), with the drive's mixing
  weights folded in, so a read is ``floor`` + one gather per coefficient + Horner; no
  offset or delay is rounded to a grid (the interpolation stays exact);
- leaves are processed in cache-sized chunks of (leaves × frames) elements with every
  intermediate computed by numpy ufuncs (no Python loop per leaf or per frame), writing
  the result straight into the caller's output;
- the world rotation is ``branch(t) · (attachment · R_Y · R_X · R_Z)``, with the three
  axis rotations applied to the attachment's columns (6 entries each) instead of
  building the local matrix and multiplying.

``trig="single"`` evaluates sin/cos in float32 (about 6e-8 absolute error, so the
transforms are rigid to ~1e-7); ``"double"`` (the default) keeps float64 throughout.

Where numba is available (a core dependency) the work runs in compiled kernels instead
(:mod:`leafwind.motion._kernels`, compiled on first use): one fused loop over leaves ×
frames for the leaves (flutter included) and one over branches × frames for the sway and
hierarchy, writing each 4×4 once. Their inputs are views (:class:`KernelDrives`) of the
rig's float64 packing, :func:`leafwind.motion.pack_rig` with ``dtype=np.float64``: the
same packing the GPU reads in float32. Their sin/cos is
float64-accurate for either ``trig``. ``jit=False`` or ``LEAFWIND_NO_JIT=1`` keeps the
numpy path above; both agree with :meth:`~leafwind.motion.hierarchy.Rig.poses` to float
rounding.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind.errors import MotionError

__all__ = ["DriveReader", "KernelDrives", "WorldPoseEngine", "branch_entries", "compose34",
           "kernel_drives"]

_CHUNK = 8192  # elements (leaves × frames) per chunk: the temporaries stay in L2
_JIT_THREAD_MIN = 1 << 16  # leaf-frames below which the compiled kernel runs in one thread


def _channel_rate(ch: Any) -> float:
    return ch.table.shape[-1] / ch.cycle


class _Read:
    """``weight · channel_index[i](t + offset[i])`` for every leaf ``i``, as cubic gathers."""

    def __init__(self, channels: tuple, index: NDArray, offset: NDArray, weight: float) -> None:
        from leafwind.noise.interp import loop_cubic_coeffs

        sizes = np.array([ch.table.shape[-1] for ch in channels], dtype=np.int64)
        rates = np.array([_channel_rate(ch) for ch in channels])
        phases = np.array([float(ch.phase) for ch in channels])
        coef = np.concatenate([loop_cubic_coeffs(ch.table) for ch in channels]) * weight
        self.c = [np.ascontiguousarray(coef[:, k]) for k in range(4)]
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        self.uniform = bool(np.all(sizes == sizes[0]) and np.all(rates == rates[0]))
        self.rate = float(rates[0])
        self.rate_i = rates[index]
        self.off = (offset + phases[index]) * self.rate_i  # per-leaf offset, in samples
        self.base = starts[index]
        self.pow2 = bool(np.all(sizes & (sizes - 1) == 0))
        self.size = int(sizes[0])
        self.size_i = sizes[index]

    def add(self, sl: slice, t: NDArray, acc: NDArray | None) -> NDArray:
        """Add this read for leaves ``sl`` at times ``t`` into ``acc`` (T, C), or return it."""
        if self.uniform:
            u = self.off[None, sl] + (t * self.rate)[:, None]
        else:
            u = t[:, None] * self.rate_i[None, sl]
            u += self.off[None, sl]
        fl = np.floor(u)
        np.subtract(u, fl, out=u)  # u is now the fraction in [0, 1)
        ii = fl.astype(np.int64)
        if self.uniform and self.pow2:
            ii &= self.size - 1
        elif self.pow2:
            ii &= (self.size_i[sl] - 1)[None, :]
        else:
            np.mod(ii, self.size_i[None, sl], out=ii)
        ii += self.base[None, sl]
        v = np.take(self.c[3], ii)
        v *= u
        tmp = np.take(self.c[2], ii, out=fl)
        v += tmp
        v *= u
        v += np.take(self.c[1], ii, out=fl)
        v *= u
        v += np.take(self.c[0], ii, out=fl)
        if acc is None:
            return v
        acc += v
        return acc


class _GustRead:
    """``g · [(1 − f_i)·G_node[i] + f_i·G_node[i]+1](t − delay[i])``: the gust field."""

    def __init__(self, drive: Any, g: float) -> None:
        lat, k = drive.gust_lattice, len(drive.gust_lattice)
        w0, w1 = 1.0 - drive.gust_frac, drive.gust_frac
        self.lower = _Read(lat, drive.gust_node, -drive.delay, g)
        self.w0 = None if k == 1 else w0
        self.upper = None
        if k > 1 and np.any(w1 > 0.0):
            self.upper = _Read(lat, (drive.gust_node + 1) % k, -drive.delay, g)
            self.w1 = w1

    def add(self, sl: slice, t: NDArray, acc: NDArray | None) -> NDArray:
        if self.w0 is None:  # one channel: the old travelling gust
            return self.lower.add(sl, t, acc)
        v = self.lower.add(sl, t, None)
        v *= self.w0[None, sl]
        if self.upper is not None:
            u = self.upper.add(sl, t, None)
            u *= self.w1[None, sl]
            v += u
        if acc is None:
            return v
        acc += v
        return acc


class DriveReader:
    """A :class:`~leafwind.motion.leaf.ChannelDrive` compiled to cubic gathers.

    ``N = (1 − g)(1 − s)·own + g·gust + (1 − g)·s·common``: the drive's convex mix with the
    weights folded into each read's coefficients (the gust field's per-leaf blend
    weights applied after its two reads).
    """

    def __init__(self, drive: Any) -> None:
        s = drive.common_weight
        self._drive = drive
        self._reads: list | None = None
        self.common = drive.common if s > 0.0 else None
        self.w_common = (1.0 - drive.gust_weight) * s

    @property
    def reads(self) -> list:
        """The per-leaf cubic reads, built on first use (the compiled kernels read the
        packed drives instead, and need only :meth:`common_values` from here)."""
        if self._reads is None:
            drive = self._drive
            g, s = drive.gust_weight, drive.common_weight
            n = len(drive)
            reads: list = []
            w_own = (1.0 - g) * (1.0 - s)
            if w_own > 0.0:
                reads.append(_Read(drive.bank, drive.index, drive.offset, w_own))
            if g > 0.0:
                reads.append(_GustRead(drive, g))
            if not reads:  # s = 1 with no gust: the common channel alone
                reads.append(_Read((drive.common,), np.zeros(n, dtype=np.intp),
                                   np.zeros(n), 0.0))
            self._reads = reads
        return self._reads

    def common_values(self, t: NDArray) -> NDArray | None:
        """The undelayed common term at ``t`` (T,), weighted; None when there is none."""
        if self.common is None:
            return None
        from leafwind.noise.interp import loop_interp

        ch = self.common
        u = (t + ch.phase) * _channel_rate(ch)
        return self.w_common * loop_interp(ch.table, u)

    def eval(self, sl: slice, t: NDArray, common: NDArray | None) -> NDArray:
        """Noise of leaves ``sl`` at ``t``: ``(T, C)`` (leaves innermost: long inner loops)."""
        acc = None
        for r in self.reads:
            acc = r.add(sl, t, acc)
        if common is not None:
            acc += common[:, None]
        return acc


def _chunks(n: int, t: int, chunk: int) -> list[tuple[slice, slice]]:
    # A chunk covers whole frames of a run of leaves, so that its part of the output
    # ((L, T, 4, 4), leaf-major) is one contiguous block that stays in cache while its
    # 12 entries are written; temporaries are (T, C), leaves innermost.
    per = max(1, chunk // max(t, 1))
    fstep = t if per > 1 or t <= chunk else chunk
    return [(slice(a, min(a + per, n)), slice(f, min(f + fstep, t)))
            for a in range(0, n, per) for f in range(0, t, fstep)]


def compose34(b: list, m: list, out: list | None = None) -> list:
    """``b · m`` for 3×4 rigid transforms stored as 12 row-major arrays (rows 0-2).

    ``out`` may give 12 arrays (views into an output) to write into.
    """
    res = [None] * 12 if out is None else out
    for r in range(3):
        b0, b1, b2 = b[4 * r], b[4 * r + 1], b[4 * r + 2]
        for c in range(4):
            o = np.multiply(b0, m[c], out=None if out is None else out[4 * r + c])
            o += b1 * m[4 + c]
            o += b2 * m[8 + c]
            if c == 3:
                o += b[4 * r + 3]
            res[4 * r + c] = o
    return res


def _rot_right(m: list, i: int, j: int, c: NDArray, s: NDArray) -> None:
    """``m ← m · R`` where R rotates in the (i, j) plane (+i towards +j): columns i, j mix.

    ``m`` is a row-major list of 9 arrays (a 3×3 matrix of arrays); updated in place.
    """
    for r in range(3):
        a, b = m[3 * r + i], m[3 * r + j]
        new_a = a * c
        new_a += b * s
        new_b = b * c
        new_b -= a * s
        m[3 * r + i], m[3 * r + j] = new_a, new_b


class KernelDrives:
    """One part's noise drives as the compiled kernels read them: a view of a rig's
    float64 packing (:func:`leafwind.motion.pack_rig` with ``dtype=np.float64``).

    ``part`` is ``"leaf"`` (the X, Y, R drives of every leaf), ``"twig"`` (the X, Y sway
    of every branch) or ``"flutter"`` (pitch, twist, curl of every leaf). :attr:`args` is
    the kernels' drive tuple ``(coef, base, size, rate, off, wown, gbase, gsize, grate,
    goff, gmix, has_gust, pow2)``: ``coef`` (C·W, 4) the cubic coefficients of every
    channel row (:meth:`PackedRig.cubic_coeffs`, row ``r`` at ``r·W``); per axis ``k`` and
    element ``i`` the segment table ``base[k, i]``, its size, its rate (samples/s) and
    offset (samples, the channel's phase included); the own read's weight ``wown[k] =
    (1 − g)(1 − s)``; the gust lattice's two nodes, their weights ``g·(1 − f)`` and
    ``g·f``, the lattice's size and rate, each element's offset (delay and phase);
    whether axis ``k`` has a gust; whether every size is a power of two. :meth:`common`
    gives the weighted common term ``(1 − g)·s·common(t)``.

    ``still=True``: every read is zero (branches without sway).
    """

    def __init__(self, packed: Any, part: str, coef: NDArray | None = None, *,
                 still: bool = False) -> None:
        p = packed
        info = np.asarray(p.chan_info, dtype=np.float64)
        width = p.noise.shape[1]
        if part == "leaf":
            rows, offs = p.leaf_chan[:, :3], p.leaf_offset[:, :3]
            delay = np.repeat(p.leaf_offset[:, 3:4], 3, axis=1)
            gust, mix = p.leaf_gust, p.leaf_mix
        elif part == "twig":
            rows, offs = p.branch_sway[:, 2:4], p.branch_offset[:, :2]
            delay = p.branch_offset[:, 2:4]
            gust, mix = p.branch_gust, p.twig_mix
        elif part == "flutter" and p.flutter_chan is not None:
            rows, offs = p.flutter_chan[:, :3], p.flutter_offset[:, :3]
            delay, gust = np.zeros_like(offs), np.zeros((offs.shape[0], 2))
            mix = np.array([[-1.0], [0.0], [-1.0], [0.0], [1.0]]).repeat(3, 1)
        else:
            raise MotionError(param="part", value=part,
                              allowed="'leaf', 'twig' or 'flutter' (a rig with flutter)")
        na, n = rows.shape[1], rows.shape[0]
        self._mix = np.asarray(mix, dtype=np.float64)
        self._info, self._noise = info, p.noise
        still = still or info.shape[0] == 0
        if still:
            coef = np.zeros((1, 4))
        elif coef is None:
            coef = np.ascontiguousarray(p.cubic_coeffs().reshape(-1, 4))
        self.coef = coef
        r = np.zeros((na, n), dtype=np.int64) if still else \
            np.ascontiguousarray(rows.T).astype(np.int64)
        size = np.ones((na, n), dtype=np.int64) if still else info[r, 0].astype(np.int64)
        rate = np.zeros((na, n)) if still else info[r, 0] / info[r, 1]
        off = np.zeros((na, n)) if still else (offs.T.astype(np.float64) + info[r, 2]) * rate
        g, s = self._mix[3], self._mix[1]
        wown = np.zeros(na) if still else (1.0 - g) * (1.0 - s)
        gbase = np.zeros((na, 2, n), dtype=np.int64)
        gsize = np.ones(na, dtype=np.int64)
        grate = np.zeros(na)
        goff = np.zeros((na, n))
        gmix = np.zeros((na, 2, n))
        has_gust = np.zeros(na, dtype=np.bool_)
        sizes = [size.ravel()]
        for k in range(na):
            if still or g[k] <= 0.0:
                continue
            first, nodes = int(self._mix[2, k]), int(self._mix[4, k])
            lat = info[first:first + nodes, :3]
            if np.any(lat != lat[0]):
                raise MotionError("the gust lattice's channels must be alike "
                                  "(size, rate, phase)")
            node = gust[:, 0].astype(np.int64)
            frac = gust[:, 1].astype(np.float64)
            has_gust[k] = True
            gbase[k, 0] = (first + node) * width
            gbase[k, 1] = (first + (node + 1) % nodes) * width
            gmix[k, 0] = g[k] * (1.0 - frac)
            gmix[k, 1] = g[k] * frac
            gsize[k] = int(lat[0, 0])
            grate[k] = lat[0, 0] / lat[0, 1]
            goff[k] = (-delay[:, k].astype(np.float64) + lat[0, 2]) * grate[k]
            sizes.append(gsize[k:k + 1])
        self.base = r * width
        allsz = np.concatenate(sizes)
        self.pow2 = bool(np.all(allsz & (allsz - 1) == 0))
        self.still = still
        #: The kernels' drive tuple.
        self.args = (self.coef, np.ascontiguousarray(self.base), np.ascontiguousarray(size),
                     np.ascontiguousarray(rate), np.ascontiguousarray(off), wown, gbase,
                     gsize, grate, goff, gmix, has_gust, self.pow2)

    @property
    def axes(self) -> int:
        return int(self.base.shape[0])

    def common(self, t: NDArray) -> NDArray[np.float64]:
        """The weighted common term of every axis at ``t`` (T,): ``(axes, T)``."""
        from leafwind.noise.interp import loop_interp

        out = np.zeros((self.axes, t.size))
        if self.still:
            return out
        for k in range(self.axes):
            cw, c = self._mix[1, k], int(self._mix[0, k])
            if cw <= 0.0 or c < 0:
                continue
            s, cycle, phase = self._info[c, :3]
            n = round(s)
            u = (t + phase) * (s / cycle)
            tab = self._noise[c, :n].astype(np.float64)
            out[k] = (1.0 - self._mix[3, k]) * cw * loop_interp(tab[:, 0], u,
                                                                slopes=tab[:, 1])
        return out


def kernel_drives(packed: Any, *, still_branches: bool = False) -> dict[str, KernelDrives]:
    """Every part's :class:`KernelDrives` of a float64 :class:`~leafwind.motion.PackedRig`
    (``"leaf"``, ``"twig"``, and ``"flutter"`` when it has flutter), sharing one
    coefficient table."""
    coef = np.ascontiguousarray(packed.cubic_coeffs().reshape(-1, 4)) \
        if packed.chan_info.shape[0] else None
    out = {"twig": KernelDrives(packed, "twig", coef, still=still_branches)}
    if packed.n_leaves:
        out["leaf"] = KernelDrives(packed, "leaf", coef)
    if packed.flutter_chan is not None:
        out["flutter"] = KernelDrives(packed, "flutter", coef)
    return out


class WorldPoseEngine:
    """World poses of a rig's leaves, ``world(t) = branch(t) · attachment · local(t)``.

    Built once per rig (it compiles the noise drives and lays the attachments out by
    entry); :meth:`world` then fills an ``(L, T, 4, 4)`` float64 array, reusable across
    frames via ``out=``. The same numbers as ``rig.poses(times).world`` to float rounding
    (``trig="double"``) or to ~1e-7 (``trig="single"``).

    Parameters
    ----------
    rig : Rig
    trig : {"double", "single"}
        Precision of sin/cos.
    threads : int, optional
        Worker threads over chunks (numpy releases the GIL in its loops). Default: the
        number of CPUs, at most 8.
    chunk : int
        Elements (leaves × frames) per chunk (numpy path).
    jit : bool, optional
        Use the compiled kernels (default: when numba is available and ``LEAFWIND_NO_JIT``
        is not set); False forces the numpy path.
    """

    def __init__(self, rig: Any, *, trig: str = "double", threads: int | None = None,
                 chunk: int = _CHUNK, jit: bool | None = None) -> None:
        if trig not in ("double", "single"):
            raise MotionError(param="trig", value=trig, allowed="'double' or 'single'")
        self.rig = rig
        lv = rig.leaves
        self.n = lv.n
        self.trig = trig
        self.chunk = int(chunk)
        self.threads = max(1, min(8, os.cpu_count() or 1) if threads is None else int(threads))
        self.readers = [DriveReader(d) for d in lv.drives]
        self.wx, self.wy, self.wr, self.dx, self.dy, self.a = (
            lv.wx, lv.wy, lv.wr, lv.dx, lv.dy, lv.a)
        att = np.asarray(rig.attachment, dtype=np.float64)
        self.att = np.ascontiguousarray(att[:, :3, :].reshape(-1, 12).T)  # (12, L)
        self.branch_index = rig.branch_index
        #: Flutter and bend (:mod:`leafwind.motion.flutter`), applied after the rigid
        #: motion as ``world · F``; None: the paper's rigid leaves, untouched.
        self.flutter = getattr(rig, "flutter", None)
        self._kernels = None
        if jit is not False:
            from leafwind.motion._kernels import get_kernels

            self._kernels = get_kernels()
            if jit and self._kernels is None:
                raise MotionError("jit=True needs numba (and LEAFWIND_NO_JIT unset)")
        if self._kernels is not None:
            from leafwind.motion.packed import pack_rig

            pk = pack_rig(rig, dtype=np.float64)
            #: The rig's float64 packing (:func:`leafwind.motion.pack_rig`) the compiled
            #: kernels read, through :class:`KernelDrives` views (None on the numpy path).
            self.packed = pk
            drives = kernel_drives(pk, still_branches=rig.branches.drives is None)
            self._leaf_drv = drives["leaf"]
            self._branch_drv = drives["twig"]
            self._fl_drv = drives.get("flutter")
            amp, disp = pk.leaf_amp, pk.leaf_disp
            self._amp = np.ascontiguousarray(
                np.stack([amp[:, 0], amp[:, 1], amp[:, 2], disp[:, 0], disp[:, 1], amp[:, 3]]))
            self._att12 = np.ascontiguousarray(pk.leaf_attachment.reshape(self.n, 12))
            self._bidx = pk.twig_index[disp[:, 3].astype(np.int64)]
            nb = pk.n_branches
            self._rest12 = np.ascontiguousarray(pk.branch_rest.reshape(nb, 12))
            self._parent = pk.branch_parent.astype(np.int64)
            self._bamp = np.ascontiguousarray(pk.branch_sway[:, :2].T)  # (2, B)
            if self._fl_drv is not None:
                self._fl = (True, self._fl_drv.args, np.ascontiguousarray(pk.flutter_amp.T),
                            np.ascontiguousarray(pk.flutter_chan[:, 3]), pk.flutter_lag,
                            pk.flutter_step)
            else:  # the kernel's flutter arguments, unread (types as with flutter)
                self._fl = (False, self._leaf_drv.args, np.zeros((4, 1)), np.zeros(1), 0.0,
                            0.0)
        else:
            self.packed = None

    @property
    def jit(self) -> bool:
        """Whether the compiled kernels do the work."""
        return self._kernels is not None

    def branch_world(self, times: ArrayLike) -> NDArray[np.float64]:
        """World transforms of every branch as ``(B, T, 12)`` (rows 0-2 of each 4×4)."""
        t = np.asarray(times, dtype=np.float64)
        if self._kernels is None:
            return np.ascontiguousarray(
                np.moveaxis(branch_entries(self.rig.branches, t,
                                           single=self.trig == "single"), 0, 2).swapaxes(0, 1))
        nb = self._parent.size
        out = np.empty((nb, t.size, 12))
        drv = self._branch_drv
        self._kernels["branches"](t, drv.args, drv.common(t), self._bamp, self._rest12,
                                  self._parent, out)
        return out

    def world(self, times: ArrayLike, *, out: NDArray | None = None,
              branch: NDArray | None = None) -> NDArray[np.float64]:
        """World transforms ``(L, T, 4, 4)`` of every leaf at ``times`` (T,).

        ``branch`` may pass precomputed ``rig.branches.poses(times)``.
        """
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise MotionError(param="times", value=f"shape {t.shape}",
                              allowed="a finite 1-D array")
        shape = (self.n, t.size, 4, 4)
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape or out.dtype != np.float64:
            raise MotionError(param="out", value=f"{out.dtype} {out.shape}",
                              allowed=f"float64 of shape {shape}")
        if self._kernels is not None:
            return self._world_jit(t, out, branch)
        if branch is None:
            bc = branch_entries(self.rig.branches, t, single=self.trig == "single")
        else:
            nb = branch.shape[0]
            bc = np.ascontiguousarray(
                np.moveaxis(branch[:, :, :3, :].reshape(nb, t.size, 12), (2, 1), (0, 1)))
        commons = [r.common_values(t) for r in self.readers]
        out[..., 3, :3] = 0.0
        out[..., 3, 3] = 1.0
        jobs = _chunks(self.n, t.size, self.chunk)

        def work(job: tuple[slice, slice]) -> None:
            sl, fs = job
            cm = [None if c is None else c[fs] for c in commons]
            self._chunk(sl, t[fs], bc[:, fs], cm, out[sl, fs])

        if self.threads > 1 and len(jobs) > 1:
            with ThreadPoolExecutor(self.threads) as pool:
                list(pool.map(work, jobs))
        else:
            for job in jobs:
                work(job)
        if self.flutter is not None:
            fl, _ = self.flutter.evaluate(t)
            out[...] = out @ self.flutter.mats(fl)
        return out

    def _run(self, t: NDArray, bw: NDArray, lo: int, hi: int, frame0: int, world: NDArray,
             full: dict | None) -> None:
        """The leaf kernel over leaves ``lo:hi`` (split over the worker threads), writing
        ``world`` and, given ``full`` (the other outputs), every array."""
        dt = world.dtype
        d2 = np.zeros((1, 1, 2), dt)
        d44 = np.zeros((1, 1, 4, 4), dt)
        o = {"noise": np.zeros((1, 3, 1), dt), "angles": np.zeros((1, 1, 3), dt),
             "displacement": d2, "local": d44, "base": d44, "flutter": d2, "bend": d2}
        o.update({k: v for k, v in (full or {}).items() if v is not None})
        has_base = full is not None and full.get("base") is not None
        has_fout = (self._fl[0] and full is not None and full.get("flutter") is not None
                    and full.get("bend") is not None)
        drv = self._leaf_drv
        args = (t, drv.args, drv.common(t), self._amp, self._att12, self._bidx, bw, *self._fl,
                lo, int(frame0), full is not None, o["noise"], o["angles"], o["displacement"],
                o["local"], world, has_base, o["base"], has_fout, o["flutter"], o["bend"])
        self._split_leaves(self._kernels["leaves"], lo, hi, t.size, args)  # type: ignore[index]

    def _split_leaves(self, kern: Any, lo: int, hi: int, keys: int, args: tuple) -> None:
        """``kern(a, b, *args)`` over leaves ``lo:hi`` in ranges, one per worker thread
        when the work (leaves x ``keys``) is large enough to pay for threads."""
        n = hi - lo
        parts = 1 if n * keys < _JIT_THREAD_MIN else min(self.threads, n)
        if parts <= 1:
            kern(lo, hi, *args)
            return
        edges = np.linspace(lo, hi, parts + 1).astype(np.int64)
        with ThreadPoolExecutor(parts) as pool:
            list(pool.map(lambda k: kern(int(edges[k]), int(edges[k + 1]), *args),
                          range(parts)))

    def _apply_flutter(self, lo: int, hi: int, t: NDArray, world: NDArray, io: int, fo: int,
                       flutter: NDArray | None, bend: NDArray | None) -> None:
        """``world ← world · F`` for leaves ``lo:hi`` (rows ``i - io``, frames ``fo :``),
        compiled, on matrices computed elsewhere (the exporters' lamina key ``local · F``),
        writing the flutter angles and bend parameters when both outputs are given; a
        no-op without flutter."""
        if self.flutter is None:
            return
        has_out = flutter is not None and bend is not None
        d2 = np.zeros((1, 1, 2), world.dtype)
        _, fdrv, famp, fpiv, lag, step = self._fl
        self._kernels["flutter"](int(lo), int(hi), np.asarray(t, dtype=np.float64), fdrv,
                                 famp, fpiv, lag, step, int(io), int(fo), world,
                                 flutter if has_out else d2, bend if has_out else d2,
                                 has_out)

    def lamina_tracks_into(self, t: NDArray, lo: int, hi: int, scale: NDArray, pl: float,
                           lam_t: NDArray, lam_r: NDArray, pet_r: NDArray,
                           pet_s: NDArray, bend: NDArray | None = None) -> None:
        """The exporters' leaf tracks of leaves ``lo:hi`` at ``t`` (T,), compiled, into
        float64 C-contiguous ``lam_t`` (n, T, 3), ``lam_r`` (n, T, 4), ``pet_r`` (n, T, 4)
        and ``pet_s`` (n, T, 3): the lamina ``local · F`` (flutter on, else ``local``) as
        translation and quaternion, the straight petiole of ``local`` (length ``pl``,
        leaf sizes ``scale`` (L,)) as quaternion and scale, signs continuous along each
        track; bit for bit what ``poses_into``'s ``local``, ``_apply_flutter`` and the
        ``leaf_tracks`` kernel give, in one pass; ``bend`` (n, T, 2), if given and flutter
        is on: the blade's (bend, curl), :attr:`Poses.bend`'s. Internal: the caller checks
        the arrays (``export._bake._bake_leaves``); leaves split over the worker threads as
        in :meth:`poses_into`."""
        drv = self._leaf_drv
        has_bd = bend is not None and self.flutter is not None
        args = (t, drv.args, drv.common(t), self._amp, *self._fl, int(lo), scale, float(pl),
                lam_t, lam_r, pet_r, pet_s, has_bd,
                bend if has_bd else np.zeros((1, 1, 2)))
        self._split_leaves(self._kernels["lamina_tracks"], lo, hi, t.size,  # type: ignore[index]
                           args)

    def _world_jit(self, t: NDArray, out: NDArray, branch: NDArray | None) -> NDArray:
        if branch is None:
            bw = self.branch_world(t)
        elif branch.ndim == 3:  # already (B, T, 12)
            bw = branch
        else:
            nb = branch.shape[0]
            bw = np.ascontiguousarray(branch[:, :, :3, :].reshape(nb, t.size, 12))
        if not out.flags.c_contiguous:
            tmp = np.empty(out.shape)
            self._world_jit(t, tmp, np.asarray(bw))
            np.copyto(out, tmp)
            return out
        self._run(t, bw, 0, self.n, 0, out, None)
        return out

    def poses_into(self, times: ArrayLike, *, noise: NDArray, angles: NDArray,
                   displacement: NDArray, local: NDArray, world: NDArray,
                   base: NDArray | None = None, branch: NDArray | None = None,
                   frame0: int = 0, leaves: tuple[int, int] | None = None,
                   flutter: NDArray | None = None, bend: NDArray | None = None
                   ) -> NDArray[np.float64]:
        """Every leaf array of :class:`~leafwind.motion.Poses` at ``times`` (T,), written
        at frames ``frame0 : frame0 + T`` of the given C-contiguous float64 outputs
        (or float32 ones, all of one type: each value computed in float64, then rounded):
        ``noise`` (L, 3, T'), ``angles`` (L, T', 3), ``displacement`` (L, T', 2),
        ``local``, ``world`` and optionally ``base`` (L, T', 4, 4). Returns the branch
        frames ``(B, T, 12)`` (rows 0-2), or uses ``branch`` given in that form.
        ``leaves=(lo, hi)``: only those leaves, into outputs of ``hi - lo`` rows.
        With flutter on (:attr:`flutter`), ``world`` includes it, and ``flutter`` and
        ``bend`` (L, T', 2), if given (both or neither), get the angles and the bend
        parameters.

        Compiled only (:attr:`jit`): one fused pass per leaf-frame, leaves split over the
        worker threads; :meth:`Rig.poses <leafwind.motion.Rig.poses>` with ``jit=False``
        is the numpy reference it is tested against.
        """
        if self._kernels is None:
            raise MotionError("poses_into needs the compiled kernels (numba)")
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise MotionError(param="times", value=f"shape {t.shape}",
                              allowed="a finite 1-D array")
        lo, hi = (0, self.n) if leaves is None else (int(leaves[0]), int(leaves[1]))
        if not 0 <= lo <= hi <= self.n:
            raise MotionError(param="leaves", value=(lo, hi), allowed=f"within [0, {self.n}]")
        n, f1 = hi - lo, int(frame0) + t.size
        for name, a, shape in (("noise", noise, (n, 3, None)),
                               ("angles", angles, (n, None, 3)),
                               ("displacement", displacement, (n, None, 2)),
                               ("local", local, (n, None, 4, 4)),
                               ("world", world, (n, None, 4, 4)),
                               ("base", base, (n, None, 4, 4)),
                               ("flutter", flutter, (n, None, 2)),
                               ("bend", bend, (n, None, 2))):
            if a is None:
                continue
            ok = (a.dtype == world.dtype and a.flags.c_contiguous and a.ndim == len(shape)
                  and all(a.shape[k] >= f1 if s is None else a.shape[k] == s
                          for k, s in enumerate(shape)))
            if not ok:
                raise MotionError(param=name, value=f"{a.dtype} {a.shape}",
                                  allowed=f"C-contiguous {world.dtype} for {n} leaves "
                                  f"and {f1} frames")
        if world.dtype not in (np.float64, np.float32):
            raise MotionError(param="world", value=str(world.dtype),
                              allowed="float64 or float32")
        if (flutter is None) != (bend is None):
            raise MotionError(param="bend" if bend is None else "flutter", value=None,
                              allowed="given with " + ("flutter" if bend is None else "bend"))
        bw = self.branch_world(t) if branch is None else branch
        self._run(t, bw, lo, hi, int(frame0), world,
                  {"noise": noise, "angles": angles, "displacement": displacement,
                   "local": local, "base": base, "flutter": flutter, "bend": bend})
        return bw

    def _chunk(self, sl: slice, t: NDArray, bc: NDArray, commons: list, out: NDArray) -> None:
        # Every temporary is (T, C): frames outer, leaves inner.
        nx, ny, nr = (r.eval(sl, t, c) for r, c in zip(self.readers, commons, strict=True))
        thx = self.wx[None, sl] * nx                          # (9)
        thy = self.wy[None, sl] * ny                          # (10)
        thr = self.wr[None, sl] * nr
        thr += self.a[None, sl] * thx                         # (13)
        sxd = np.multiply(self.dx[None, sl], nx, out=nx)      # (11)
        syd = np.multiply(self.dy[None, sl], ny, out=ny)      # (12)
        trig = [_trig(th, self.trig == "single") for th in (thy, thx, thr)]
        a = self.att[:, None, sl]  # (12, 1, C): attachment rows r0 (0-3), r1 (4-7), r2 (8-11)
        # attachment · T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR): R_Y mixes columns z, x
        # (+z towards +x); R_X mixes y, z; R_Z mixes x, y.
        cy, sy = trig[0]
        m: list = [None] * 9
        for r in range(3):
            ax, az = a[4 * r], a[4 * r + 2]
            m[3 * r + 2] = az * cy
            m[3 * r + 2] += ax * sy
            m[3 * r] = ax * cy
            m[3 * r] -= az * sy
            m[3 * r + 1] = a[4 * r + 1]
        _rot_right(m, 1, 2, *trig[1])
        _rot_right(m, 0, 1, *trig[2])
        loc = []
        for r in range(3):
            v = a[4 * r] * sxd
            v += a[4 * r + 1] * syd
            v += a[4 * r + 3]
            loc += [m[3 * r], m[3 * r + 1], m[3 * r + 2], v]
        # branch(t) · (...): the branch entries gathered for these leaves, composed into
        # contiguous temporaries, then copied into the output block in one pass.
        b = np.take(bc, self.branch_index[sl], axis=2)  # (12, T, C)
        tmp = np.empty((12, *cy.shape))
        compose34(list(b), loc, list(tmp))
        np.copyto(out[:, :, :3, :], tmp.reshape(3, 4, *cy.shape).transpose(3, 2, 0, 1))


def _trig(th: NDArray, single: bool) -> tuple[NDArray, NDArray]:
    if single:
        f = th.astype(np.float32)
        return np.cos(f).astype(np.float64), np.sin(f).astype(np.float64)
    return np.cos(th), np.sin(th)


def branch_entries(branches: Any, times: NDArray, *, single: bool = False) -> NDArray:
    """World transforms of every branch as ``(12, T, B)`` row-major 3×4 entries.

    The same numbers as :meth:`BranchSet.poses` (to float rounding), computed entry by
    entry: sway ``R_Y(φY) · R_X(φX)`` applied to each rest frame's columns, then the
    hierarchy composed level by level.
    """
    t = np.asarray(times, dtype=np.float64)
    nb = len(branches)
    rest = np.ascontiguousarray(branches.rest[:, :3, :].reshape(nb, 12).T)[:, None, :]
    m = [np.broadcast_to(rest[k], (t.size, nb)) for k in range(12)]
    if branches.drives is not None:
        full = slice(0, nb)
        phi = []
        for k in range(2):
            rd = DriveReader(branches.drives[k])
            phi.append(branches.amplitude[None, :, k] * rd.eval(full, t, rd.common_values(t)))
        cy, sy = _trig(phi[1], single)
        cx, sx = _trig(phi[0], single)
        rot = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]]
        for r in range(3):
            ax, az = rot[3 * r], rot[3 * r + 2]
            new_z = az * cy
            new_z += ax * sy
            new_x = ax * cy
            new_x -= az * sy
            rot[3 * r], rot[3 * r + 2] = new_x, new_z
        _rot_right(rot, 1, 2, cx, sx)
        m = [rot[0], rot[1], rot[2], m[3], rot[3], rot[4], rot[5], m[7],
             rot[6], rot[7], rot[8], m[11]]
    out = np.empty((12, t.size, nb))
    for level in branches._levels:
        par = branches.parent[level]
        roots = level[par < 0]
        for k in range(12):
            out[k][:, roots] = m[k][:, roots]
        kids = level[par >= 0]
        if kids.size:
            pk = branches.parent[kids]
            res = compose34([out[k][:, pk] for k in range(12)], [m[k][:, kids] for k in range(12)])
            for k in range(12):
                out[k][:, kids] = res[k]
    return out
