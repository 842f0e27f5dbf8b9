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
frames for the leaves and one over branches × frames for the sway and hierarchy, reading
the same precomputed cubic coefficients and writing each 4×4 once. Their sin/cos is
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

__all__ = ["DriveReader", "WorldPoseEngine", "branch_entries", "compose34"]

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


class _PackedDrives:
    """Several drives (one per axis) as the flat arrays the compiled kernels read.

    Per axis ``k`` and leaf ``i``: ``base[k, i]``, ``size[k, i]`` (the segment table of its
    bank channel inside ``coef``), ``rate[k, i]`` (samples/s) and ``off[k, i]`` (samples);
    the gust's ``gsize[k]``, ``grate[k]`` (its lattice's channels are alike) and per
    leaf ``goff[k, i]``, the segment tables of its two lattice nodes ``gbase[k, 0:2, i]``
    and their blend weights ``gmix[k, 0:2, i]``. The mixing weights are folded into the
    coefficients, as in :class:`DriveReader`.
    """

    def __init__(self, drives: tuple) -> None:
        from leafwind.noise.interp import loop_cubic_coeffs

        na = len(drives)
        n = len(drives[0])
        tables: list[NDArray] = []
        start = 0

        def add(ch: Any, w: float) -> int:
            nonlocal start
            c = loop_cubic_coeffs(ch.table) * w
            tables.append(c)
            s0, start = start, start + c.shape[0]
            return s0

        self.base = np.zeros((na, n), dtype=np.int64)
        self.size = np.ones((na, n), dtype=np.int64)
        self.rate = np.zeros((na, n))
        self.off = np.zeros((na, n))
        self.gbase = np.zeros((na, 2, n), dtype=np.int64)
        self.gsize = np.ones(na, dtype=np.int64)
        self.grate = np.zeros(na)
        self.goff = np.zeros((na, n))
        self.gmix = np.zeros((na, 2, n))
        self.has_gust = np.zeros(na, dtype=np.bool_)
        self.readers = [DriveReader(d) for d in drives]
        sizes_all = []
        for k, d in enumerate(drives):
            g, s = d.gust_weight, d.common_weight
            w_own = (1.0 - g) * (1.0 - s)
            starts = np.array([add(ch, w_own) for ch in d.bank], dtype=np.int64)
            sizes = np.array([ch.table.shape[-1] for ch in d.bank], dtype=np.int64)
            rates = np.array([_channel_rate(ch) for ch in d.bank])
            phases = np.array([float(ch.phase) for ch in d.bank])
            self.base[k] = starts[d.index]
            self.size[k] = sizes[d.index]
            self.rate[k] = rates[d.index]
            self.off[k] = (d.offset + phases[d.index]) * self.rate[k]
            sizes_all.append(sizes)
            if g > 0.0:
                self.has_gust[k] = True
                lat = d.gust_lattice
                first = lat[0]
                if any(ch.table.shape != first.table.shape or ch.phase != first.phase
                       or _channel_rate(ch) != _channel_rate(first) for ch in lat):
                    raise MotionError("the gust lattice's channels must be alike "
                                      "(size, rate, phase)")
                gstarts = np.array([add(ch, g) for ch in lat], dtype=np.int64)
                self.gbase[k, 0] = gstarts[d.gust_node]
                self.gbase[k, 1] = gstarts[(d.gust_node + 1) % len(lat)]
                self.gmix[k, 0] = 1.0 - d.gust_frac
                self.gmix[k, 1] = d.gust_frac
                self.gsize[k] = first.table.shape[-1]
                self.grate[k] = _channel_rate(first)
                self.goff[k] = (-d.delay + float(first.phase)) * self.grate[k]
                sizes_all.append(self.gsize[k:k + 1])
        self.coef = np.ascontiguousarray(np.concatenate(tables))
        allsz = np.concatenate(sizes_all)
        self.pow2 = bool(np.all(allsz & (allsz - 1) == 0))

    def common(self, t: NDArray) -> NDArray:
        """The weighted common term of every axis at ``t``: ``(axes, T)``."""
        out = np.zeros((len(self.readers), t.size))
        for k, r in enumerate(self.readers):
            c = r.common_values(t)
            if c is not None:
                out[k] = c
        return out

    def args(self, t: NDArray) -> tuple:
        return (self.coef, self.base, self.size, self.rate, self.off, self.gbase, self.gsize,
                self.grate, self.goff, self.gmix, self.has_gust, self.common(t), self.pow2)


def still_branch_args(nb: int) -> tuple:
    """The branch kernel's drive arguments (before ``common`` and ``pow2``) for ``nb``
    branches without sway: every read is zero."""
    z = np.zeros((2, nb))
    zi = np.zeros((2, nb), dtype=np.int64)
    return (np.zeros((1, 4)), zi, zi + 1, z, z, np.zeros((2, 2, nb), dtype=np.int64),
            np.ones(2, dtype=np.int64), np.zeros(2), z, np.zeros((2, 2, nb)),
            np.zeros(2, dtype=np.bool_))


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
            self._leaf_pack = _PackedDrives(lv.drives)
            self._amp = np.ascontiguousarray(np.stack([lv.wx, lv.wy, lv.wr, lv.dx, lv.dy, lv.a]))
            self._att12 = np.ascontiguousarray(self.att.T)  # (L, 12)
            self._bidx = self.branch_index.astype(np.int64)
            br = rig.branches
            nb = len(br)
            self._rest12 = np.ascontiguousarray(br.rest[:, :3, :].reshape(nb, 12))
            self._parent = br.parent.astype(np.int64)
            self._bamp = np.ascontiguousarray(br.amplitude.T)  # (2, B)
            self._branch_pack = None if br.drives is None else _PackedDrives(br.drives)
            if self.flutter is not None:
                fs = self.flutter
                self._fl_pack = _PackedDrives(fs.drives)
                self._fl_amp = np.ascontiguousarray(
                    np.stack([fs.pitch, fs.twist, fs.bend, fs.curl]))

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
        if self._branch_pack is None:  # no sway: rest frames composed down the tree
            z = np.zeros((2, nb))
            args = (*still_branch_args(nb), np.zeros((2, t.size)), True)
            amp = z
        else:
            amp = self._bamp
            args = self._branch_pack.args(t)
        self._kernels["branches"](t, *args, amp, self._rest12, self._parent, out)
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

    def _apply_flutter(self, lo: int, hi: int, t: NDArray, world: NDArray, io: int, fo: int,
                       flutter: NDArray | None, bend: NDArray | None) -> None:
        """``world ← world · F`` for leaves ``lo:hi`` (compiled), writing the flutter
        angles and bend parameters when their outputs are given."""
        if self.flutter is None:
            return
        pk = self._fl_pack
        has_out = flutter is not None
        fl = flutter if has_out else np.zeros((1, 1, 2))
        bd = bend if has_out else np.zeros((1, 1, 2))
        self._kernels["flutter"](lo, hi, t, pk.coef, pk.base, pk.size, pk.rate, pk.off,
                                 pk.pow2, self._fl_amp, float(self.flutter.lag),
                                 float(self.flutter.step), self.flutter.pivot, io, fo, world,
                                 fl, bd, has_out)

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
        args = (t, *self._leaf_pack.args(t), self._amp, self._att12, self._bidx, bw, out)
        kern = self._kernels["leaves"]  # type: ignore[index]
        n = self.n

        def part(lo: int, hi: int) -> None:
            kern(lo, hi, *args)
            self._apply_flutter(lo, hi, t, out, 0, 0, None, None)

        parts = 1 if n * t.size < _JIT_THREAD_MIN else min(self.threads, n)
        if parts <= 1:
            part(0, n)
            return out
        edges = np.linspace(0, n, parts + 1).astype(np.int64)
        with ThreadPoolExecutor(parts) as pool:
            list(pool.map(lambda k: part(int(edges[k]), int(edges[k + 1])), range(parts)))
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
        ``bend`` (L, T', 2), if given, get the angles and the bend parameters.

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
        bw = self.branch_world(t) if branch is None else branch
        if self.flutter is not None and world.dtype != np.float64:
            # world · F in float64, then rounded once, as every other value.
            given = {"noise": noise, "angles": angles, "displacement": displacement,
                     "local": local, "world": world, "base": base, "flutter": flutter,
                     "bend": bend}
            tmp = {k: np.empty((a.shape[0], 3, t.size) if k == "noise"
                               else (a.shape[0], t.size, *a.shape[2:]))
                   for k, a in given.items() if a is not None}
            self.poses_into(t, branch=bw, leaves=(lo, hi), **tmp)
            f0 = int(frame0)
            for k, a in tmp.items():
                if k == "noise":
                    given[k][:, :, f0:f1] = a
                else:
                    given[k][:, f0:f1] = a
            return bw
        has_base = base is not None
        bases = base if has_base else np.zeros((1, 1, 4, 4), world.dtype)
        args = (t, *self._leaf_pack.args(t), self._amp, self._att12, self._bidx, bw,
                lo, int(frame0), noise, angles, displacement, local, world, has_base, bases)
        kern = self._kernels["leaves_full"]

        def part(a: int, b: int) -> None:
            kern(a, b, *args)
            self._apply_flutter(a, b, t, world, lo, int(frame0), flutter, bend)

        parts = 1 if n * t.size < _JIT_THREAD_MIN else min(self.threads, n)
        if parts <= 1:
            part(lo, hi)
            return bw
        edges = np.linspace(lo, hi, parts + 1).astype(np.int64)
        with ThreadPoolExecutor(parts) as pool:
            list(pool.map(lambda k: part(int(edges[k]), int(edges[k + 1])), range(parts)))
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
