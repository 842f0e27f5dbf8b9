"""Compiled kernels of the world-pose update (numba), used by :mod:`.engine`.

One fused loop over leaves × frames, in blocks of leaf-frames: per block the three noise
drives are read (own bank channel, the gust field's two lattice nodes and the per-frame
common term, mixed convexly: :func:`_drive_block`, shared with the branches), eqs.
(9)-(13) applied (:func:`_angles_block`), the flutter angles read
(:func:`_flutter_block`), every sin/cos of the block taken at once, then per leaf-frame
the local matrix, ``branch · attachment`` and ``world = base · local · F`` written
straight into the outputs; no temporaries. :func:`_leaves` writes ``world`` alone (the
pose update) or every array of :class:`~leafwind.motion.Poses` (``full``): one body. The
branches get the same treatment (sway, then the hierarchy in parent-first order).
:func:`_lamina_tracks` runs the same blocks for the exporters, from the drives straight to
the glTF leaf tracks (lamina ``local · F``, petiole, quaternions), no matrices stored.

The drives arrive as a view of the rig's float64 packing
(:class:`leafwind.motion.engine.KernelDrives` of :func:`leafwind.motion.pack_rig`): one
table of every channel's cubic coefficients and, per axis and element, where to read it.

sin/cos are evaluated together by a Cody–Waite reduction to [−π/4, π/4] and fdlibm's
kernel polynomials (error below 2 ulp for the bounded angles here; ``math.sin``/``cos``
beyond |x| > 1e5), which is several times cheaper than two libm calls.

Like :mod:`leafwind.noise._kernels`, numba is imported (and the kernels compiled, with an
on-disk cache) on first use only; ``LEAFWIND_NO_JIT=1`` or a missing numba leaves the
numpy engine in charge. The two paths agree to float rounding (~1e-15), not bit for bit:
a test checks both against :meth:`leafwind.motion.Rig.poses`.
"""

from __future__ import annotations

import math

import numpy as np

from leafwind._jit import JIT_OPTIONS, LazyKernel

__all__ = ["get_kernels"]

_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of π/2
_PIO2_1T = 6.07710050650619224932e-11  # π/2 − _PIO2_1
_INV_PIO2 = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


def _sincos(x):  # pragma: no cover - compiled by numba
    if abs(x) > 1e5:
        return math.sin(x), math.cos(x)
    k = math.floor(x * _INV_PIO2 + 0.5)
    r = (x - k * _PIO2_1) - k * _PIO2_1T
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    q = int(k) & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


def _cubic(coef, base, mask, size, pow2, u):  # pragma: no cover - compiled by numba
    fl = math.floor(u)
    f = u - fl
    i = int(fl)
    if pow2:
        i &= mask
    else:
        i %= size
    j = base + i
    return ((coef[j, 3] * f + coef[j, 2]) * f + coef[j, 1]) * f + coef[j, 0]


def _gust(coef, b0, b1, w0, w1, mask, size, pow2, u):  # pragma: no cover - numba
    """The gust field's blend of its two lattice nodes (segment tables ``b0``, ``b1``)."""
    v = w0 * _cubic(coef, b0, mask, size, pow2, u)
    if w1 > 0.0:
        v += w1 * _cubic(coef, b1, mask, size, pow2, u)
    return v


_BLK = 128  # leaf-frames per block: the angles of a block live in a small L1 scratch


def _sincos_block(x, s, c, m):  # pragma: no cover - compiled by numba
    """``s[j], c[j] = sin(x[j]), cos(x[j])`` for ``j < m``: branch-free, so it vectorises."""
    big = 0.0
    for j in range(m):
        big = max(big, abs(x[j]))
    if big > 1e5:
        for j in range(m):
            s[j] = math.sin(x[j])
            c[j] = math.cos(x[j])
        return
    for j in range(m):
        xj = x[j]
        k = math.floor(xj * _INV_PIO2 + 0.5)
        r = (xj - k * _PIO2_1) - k * _PIO2_1T
        z = r * r
        sn = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
        cs = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (
            _C5 + z * _C6)))))
        q = k - 4.0 * math.floor(k * 0.25)  # quadrant 0, 1, 2 or 3, as a float
        swap = (q == 1.0) | (q == 3.0)
        s0 = cs if swap else sn
        c0 = sn if swap else cs
        s[j] = -s0 if q >= 2.0 else s0
        c[j] = -c0 if (q == 1.0) | (q == 2.0) else c0


def _rot_yx(a00, a01, a02, a10, a11, a12, a20, a21, a22, sy, cy, sx,
            cx):  # pragma: no cover - compiled by numba
    """``a · R_Y(θY) · R_X(θX)`` of a 3×3 ``a`` (row-major), by columns: R_Y mixes z and
    x (+z towards +x), then R_X mixes y and z; given the angles' sin and cos."""
    m00 = a00 * cy - a02 * sy
    m02 = a02 * cy + a00 * sy
    m10 = a10 * cy - a12 * sy
    m12 = a12 * cy + a10 * sy
    m20 = a20 * cy - a22 * sy
    m22 = a22 * cy + a20 * sy
    return (m00, a01 * cx + m02 * sx, m02 * cx - a01 * sx,
            m10, a11 * cx + m12 * sx, m12 * cx - a11 * sx,
            m20, a21 * cx + m22 * sx, m22 * cx - a21 * sx)


def _local_rot(sy, cy, sx, cx, sr, cr):  # pragma: no cover - compiled by numba
    """The rotation of :func:`leafwind.motion.leaf.mat_leaf_local`, R_Y(θY) · R_X(θX) ·
    R_Z(θR), entry by entry (row-major), from the angles' sin and cos."""
    sysx = sy * sx
    cysx = cy * sx
    return (sysx * sr + cy * cr, sysx * cr - cy * sr, sy * cx,
            cx * sr, cx * cr, -sx,
            cysx * sr - sy * cr, cysx * cr + sy * sr, cy * cx)


def _advance(i, f, m, nt):  # pragma: no cover - compiled by numba
    """The (element, frame) pair ``m`` pairs after ``(i, f)``, frames innermost."""
    f += m
    return i + f // nt, f % nt


def _drive_block(drv, common, times, i0, f0, m, nbuf, blk):  # pragma: no cover - numba
    """The drives' noise for ``m`` (element, frame) pairs from ``(i0, f0)``: axis ``k``
    of pair ``j`` into ``nbuf[k * blk + j]``.

    ``drv`` is a drive view (:class:`leafwind.motion.engine.KernelDrives`): per axis
    ``k`` and element ``i``, its own channel's segment table ``coef[base[k, i] + seg]``
    read at ``t·rate[k, i] + off[k, i]`` samples with weight ``wown[k]``; the gust field
    (if ``has_gust[k]``: lattice nodes ``gbase[k, :, i]`` blended by ``gmix[k, :, i]``,
    the gust weight included) at ``t·grate[k] + goff[k, i]``; plus ``common[k, f]``, the
    weighted common channel. The convex mix of :class:`~leafwind.motion.ChannelDrive`.
    """
    coef, base, size, rate, off, wown, gbase, gsize, grate, goff, gmix, has_gust, pow2 = drv
    nt = times.size
    for k in range(base.shape[0]):
        w = wown[k]
        gz = gsize[k]
        gm = gz - 1
        gr = grate[k]
        o = k * blk
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            b0 = base[k, i]
            z = size[k, i]
            msk = z - 1
            r = rate[k, i]
            of = off[k, i]
            if has_gust[k]:
                g0, g1 = gbase[k, 0, i], gbase[k, 1, i]
                w0, w1 = gmix[k, 0, i], gmix[k, 1, i]
                go = goff[k, i]
                for ff in range(f, fe):
                    t = times[ff]
                    v = w * _cubic(coef, b0, msk, z, pow2, t * r + of) + common[k, ff]
                    nbuf[o + j + ff - f] = v + _gust(coef, g0, g1, w0, w1, gm, gz, pow2,
                                                     t * gr + go)
            else:
                for ff in range(f, fe):
                    nbuf[o + j + ff - f] = (w * _cubic(coef, b0, msk, z, pow2,
                                                       times[ff] * r + of) + common[k, ff])
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1


def _angles_block(amp, nt, i0, f0, m, nbuf, ang, dsp, blk):  # pragma: no cover - numba
    """Eqs. (9)-(13) for the block's leaf-frames: ``ang`` gets θY, θX, θR (rows of
    ``blk``, the order the rotations are applied), ``dsp`` SX, SY; ``amp`` (6, L): WX WY
    WR DX DY a."""
    i = i0
    f = f0
    j = 0
    while j < m:
        fe = min(nt, f + m - j)
        wx, wy, wr = amp[0, i], amp[1, i], amp[2, i]
        dx, dy, a = amp[3, i], amp[4, i], amp[5, i]
        for jj in range(j, j + fe - f):
            nx = nbuf[jj]
            ny = nbuf[blk + jj]
            thx = wx * nx                              # (9)
            ang[jj] = wy * ny                          # (10)
            ang[blk + jj] = thx
            ang[2 * blk + jj] = wr * nbuf[2 * blk + jj] + a * thx   # (13)
            dsp[jj] = dx * nx                          # (11)
            dsp[blk + jj] = dy * ny                    # (12)
        j += fe - f
        f = fe
        if f == nt:
            f = 0
            i += 1


def _flutter_block(fdrv, famp, lag, step, times, i0, f0, m, ang, row0, fbd, blk,
                   has_out):  # pragma: no cover - compiled by numba
    """:class:`leafwind.motion.flutter.FlutterSet`'s angles for the block: χ and ψ into
    ``ang`` rows ``row0`` and ``row0 + 1`` (of ``blk``), and (if ``has_out``) bend and
    curl into ``fbd`` rows 0 and 1.
    Drives 0 pitch, 1 twist, 2 curl (own channels only); ``famp`` (4, L): P, Q, B, C.
    Pitch and twist read their drive's increment over ``step`` s, ``(N(t) − N(t − step))
    / 2``; the bend is the pitch band ``lag`` s late."""
    coef, base, size, rate, off = fdrv[0], fdrv[1], fdrv[2], fdrv[3], fdrv[4]
    pow2 = fdrv[12]
    nt = times.size
    i = i0
    f = f0
    j = 0
    while j < m:
        fe = min(nt, f + m - j)
        b0, z0, r0, o0 = base[0, i], size[0, i], rate[0, i], off[0, i]
        b1, z1, r1, o1 = base[1, i], size[1, i], rate[1, i], off[1, i]
        b2, z2, r2, o2 = base[2, i], size[2, i], rate[2, i], off[2, i]
        p, q, bnd, crl = famp[0, i], famp[1, i], famp[2, i], famp[3, i]
        for ff in range(f, fe):
            jj = j + ff - f
            t = times[ff]
            ang[row0 * blk + jj] = p * (0.5 * (
                _cubic(coef, b0, z0 - 1, z0, pow2, t * r0 + o0)
                - _cubic(coef, b0, z0 - 1, z0, pow2, (t - step) * r0 + o0)))
            ang[(row0 + 1) * blk + jj] = q * (0.5 * (
                _cubic(coef, b1, z1 - 1, z1, pow2, t * r1 + o1)
                - _cubic(coef, b1, z1 - 1, z1, pow2, (t - step) * r1 + o1)))
            if has_out:
                tl = t - lag
                fbd[jj] = -bnd * (0.5 * (
                    _cubic(coef, b0, z0 - 1, z0, pow2, tl * r0 + o0)
                    - _cubic(coef, b0, z0 - 1, z0, pow2, (tl - step) * r0 + o0)))
                fbd[blk + jj] = crl * (0.5 + 0.5 * _cubic(coef, b2, z2 - 1, z2, pow2,
                                                          t * r2 + o2))
        j += fe - f
        f = fe
        if f == nt:
            f = 0
            i += 1


def _leaves(lo, hi, times, drv, common, amp, att, bidx, bw, fl_on, fdrv, famp, fpiv, lag,
            step, io, fo, full, noise, angles, disp, local, world, has_base, bases,
            has_fout, fl_out, bd_out):  # pragma: no cover - compiled by numba
    """Poses of leaves ``lo:hi`` at ``times``, written at rows ``i - io`` and frames
    ``fo + f`` of the outputs: ``world`` (L', T', 4, 4) always, ``branch · attachment ·
    local · F``; with ``full`` also ``noise`` (L', 3, T'), ``angles`` (L', T', 3),
    ``disp`` (L', T', 2) and ``local`` (L', T', 4, 4), and ``bases`` (``branch ·
    attachment``) if ``has_base``; with flutter on (``fl_on``, drives ``fdrv``, ``famp``
    (4, L), pivots ``fpiv`` (L,)) ``F`` is the blade's flutter (else the identity) and,
    if ``has_fout``, ``fl_out`` and ``bd_out`` (L', T', 2) get its angles and (bend,
    curl). ``drv``: the leaves' three drives (X, Y, R); ``att`` (L, 12): attachment rows
    0-2; ``bw`` (B, T, 12): branch world rows 0-2, ``bidx`` (L,) each leaf's branch.

    The (leaf, frame) pairs run in blocks of ``_BLK`` (leaf-major): every drive read and
    eqs. (9)-(13) of the block first (:func:`_drive_block`, :func:`_angles_block`,
    :func:`_flutter_block`), then every sin/cos of the block in one vectorised loop, then
    per pair ``local`` entry by entry as :func:`leafwind.motion.leaf.mat_leaf_local`
    writes it, ``base = branch · attachment`` and ``world = base · local · F`` as 3×4
    products, stored once: no temporaries beyond the block's scratch.
    """
    nt = times.size
    blk = _BLK
    nbuf = np.zeros(3 * blk)
    ang = np.zeros(5 * blk)
    sn = np.zeros(5 * blk)
    cs = np.zeros(5 * blk)
    dsp = np.zeros(2 * blk)
    fbd = np.zeros(2 * blk)
    nang = 5 * blk if fl_on else 3 * blk
    total = (hi - lo) * nt
    i0 = lo
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        _drive_block(drv, common, times, i0, f0, m, nbuf, blk)
        _angles_block(amp, nt, i0, f0, m, nbuf, ang, dsp, blk)
        if fl_on:
            _flutter_block(fdrv, famp, lag, step, times, i0, f0, m, ang, 3, fbd, blk,
                           has_fout)
        _sincos_block(ang, sn, cs, nang)
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            a00, a01, a02, a03 = att[i, 0], att[i, 1], att[i, 2], att[i, 3]
            a10, a11, a12, a13 = att[i, 4], att[i, 5], att[i, 6], att[i, 7]
            a20, a21, a22, a23 = att[i, 8], att[i, 9], att[i, 10], att[i, 11]
            bb = bw[bidx[i]]
            row = i - io
            wo = world[row]
            pv = fpiv[i] if fl_on else 0.0
            for ff in range(f, fe):
                jj = j + ff - f
                g = fo + ff
                sy_, cy_ = sn[jj], cs[jj]
                sx_, cx_ = sn[blk + jj], cs[blk + jj]
                sr_, cr_ = sn[2 * blk + jj], cs[2 * blk + jj]
                l03 = dsp[jj]
                l13 = dsp[blk + jj]
                if full:
                    # local entry by entry (mat_leaf_local), stored; world = base · local
                    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _local_rot(
                        sy_, cy_, sx_, cx_, sr_, cr_)
                    r03, r13, r23 = l03, l13, 0.0
                    nz = noise[row]
                    nz[0, g] = nbuf[jj]
                    nz[1, g] = nbuf[blk + jj]
                    nz[2, g] = nbuf[2 * blk + jj]
                    an = angles[row, g]
                    an[0] = ang[blk + jj]
                    an[1] = ang[jj]
                    an[2] = ang[2 * blk + jj]
                    di = disp[row, g]
                    di[0] = l03
                    di[1] = l13
                    w = local[row, g]
                    w[0, 0], w[0, 1], w[0, 2], w[0, 3] = r00, r01, r02, r03
                    w[1, 0], w[1, 1], w[1, 2], w[1, 3] = r10, r11, r12, r13
                    w[2, 0], w[2, 1], w[2, 2], w[2, 3] = r20, r21, r22, 0.0
                    w[3, 0], w[3, 1], w[3, 2], w[3, 3] = 0.0, 0.0, 0.0, 1.0
                else:
                    # attachment · T(SX, SY, 0) · R_Y · R_X · R_Z by columns (R_Y mixes
                    # z, x; R_X y, z; R_Z x, y); world = branch · that
                    m00, m01, r02, m10, m11, r12, m20, m21, r22 = _rot_yx(
                        a00, a01, a02, a10, a11, a12, a20, a21, a22, sy_, cy_, sx_, cx_)
                    r00 = m00 * cr_ + m01 * sr_
                    r01 = m01 * cr_ - m00 * sr_
                    r10 = m10 * cr_ + m11 * sr_
                    r11 = m11 * cr_ - m10 * sr_
                    r20 = m20 * cr_ + m21 * sr_
                    r21 = m21 * cr_ - m20 * sr_
                    r03 = a00 * l03 + a01 * l13 + a03
                    r13 = a10 * l03 + a11 * l13 + a13
                    r23 = a20 * l03 + a21 * l13 + a23
                # F (flutter.mat_flutter): R_X(χ) · R_Z(ψ) about the pivot on the midrib.
                fsx = fcx = fsz = fcz = f10 = f11 = f20 = f21 = t1 = t2 = 0.0
                if fl_on:
                    fsx, fcx = sn[3 * blk + jj], cs[3 * blk + jj]
                    fsz, fcz = sn[4 * blk + jj], cs[4 * blk + jj]
                    f10, f11 = fcx * fsz, fcx * fcz
                    f20, f21 = fsx * fsz, fsx * fcz
                    t1 = fsx * pv
                    t2 = pv * (1.0 - fcx)
                q = bb[ff]
                o = wo[g]
                for r in range(3):
                    q0, q1, q2, q3 = q[4 * r], q[4 * r + 1], q[4 * r + 2], q[4 * r + 3]
                    if full:  # the left factor: base = branch · attachment
                        b0 = q0 * a00 + q1 * a10 + q2 * a20
                        b1 = q0 * a01 + q1 * a11 + q2 * a21
                        b2 = q0 * a02 + q1 * a12 + q2 * a22
                        b3 = q0 * a03 + q1 * a13 + q2 * a23 + q3
                        if has_base:
                            e = bases[row, g]
                            e[r, 0], e[r, 1], e[r, 2], e[r, 3] = b0, b1, b2, b3
                    else:  # the branch
                        b0, b1, b2, b3 = q0, q1, q2, q3
                    w0 = b0 * r00 + b1 * r10 + b2 * r20
                    w1 = b0 * r01 + b1 * r11 + b2 * r21
                    w2 = b0 * r02 + b1 * r12 + b2 * r22
                    w3 = b0 * r03 + b1 * r13 + b2 * r23 + b3
                    if fl_on:
                        o[r, 0] = w0 * fcz + w1 * f10 + w2 * f20
                        o[r, 1] = w1 * f11 + w2 * f21 - w0 * fsz
                        o[r, 2] = w2 * fcx - w1 * fsx
                        o[r, 3] = w3 + w1 * t1 + w2 * t2
                    else:
                        o[r, 0], o[r, 1], o[r, 2], o[r, 3] = w0, w1, w2, w3
                o[3, 0], o[3, 1], o[3, 2], o[3, 3] = 0.0, 0.0, 0.0, 1.0
                if has_base:
                    e = bases[row, g]
                    e[3, 0], e[3, 1], e[3, 2], e[3, 3] = 0.0, 0.0, 0.0, 1.0
                if has_fout:
                    fo_ = fl_out[row, g]
                    fo_[0], fo_[1] = ang[3 * blk + jj], ang[4 * blk + jj]
                    bo = bd_out[row, g]
                    bo[0], bo[1] = fbd[jj], fbd[blk + jj]
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        i0, f0 = _advance(i0, f0, m, nt)
        done += m


def _flutter(lo, hi, times, fdrv, famp, fpiv, lag, step, io, fo, world, fl_out, bd_out,
             has_out):  # pragma: no cover - compiled by numba
    """``world ← world · F`` for leaves ``lo:hi`` (rows ``i - io``, frames ``fo + f`` of
    ``world`` (L', T', 4, 4)): the flutter alone, on matrices computed elsewhere (the
    exporters' lamina key, ``local · F``); the angles and (bend, curl) into ``fl_out`` and
    ``bd_out`` (L', T', 2) if ``has_out``. The same blocks and helpers as :func:`_leaves`.
    """
    nt = times.size
    blk = _BLK
    ang = np.zeros(2 * blk)
    sn = np.zeros(2 * blk)
    cs = np.zeros(2 * blk)
    fbd = np.zeros(2 * blk)
    total = (hi - lo) * nt
    i0 = lo
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        _flutter_block(fdrv, famp, lag, step, times, i0, f0, m, ang, 0, fbd, blk, has_out)
        _sincos_block(ang, sn, cs, 2 * blk)
        i = i0
        f = f0
        for jj in range(m):
            sx, cx = sn[jj], cs[jj]
            sz, cz = sn[blk + jj], cs[blk + jj]
            pv = fpiv[i]
            f10, f11 = cx * sz, cx * cz
            f20, f21 = sx * sz, sx * cz
            t1 = sx * pv
            t2 = pv * (1.0 - cx)
            g = fo + f
            w = world[i - io, g]
            for r in range(3):
                q0, q1, q2 = w[r, 0], w[r, 1], w[r, 2]
                w[r, 0] = q0 * cz + q1 * f10 + q2 * f20
                w[r, 1] = q1 * f11 + q2 * f21 - q0 * sz
                w[r, 2] = q2 * cx - q1 * sx
                w[r, 3] = w[r, 3] + q1 * t1 + q2 * t2
            if has_out:
                fl_out[i - io, g, 0], fl_out[i - io, g, 1] = ang[jj], ang[blk + jj]
                bd_out[i - io, g, 0], bd_out[i - io, g, 1] = fbd[jj], fbd[blk + jj]
            f += 1
            if f == nt:
                f = 0
                i += 1
        i0, f0 = _advance(i0, f0, m, nt)
        done += m


def _branches(times, drv, common, amp, rest, parent, out):  # pragma: no cover - numba
    """World poses of every branch, ``out`` (B, T, 12): rest · R_Y(φY) · R_X(φX), composed
    with the parent's (parents come first, so a block's pairs in order find theirs
    done). ``drv``: the branches' two drives (X, Y), read as the leaves' are, in blocks;
    ``amp`` (2, B)."""
    nb = parent.size
    nt = times.size
    blk = _BLK
    nbuf = np.zeros(2 * blk)
    ang = np.zeros(2 * blk)
    sn = np.zeros(2 * blk)
    cs = np.zeros(2 * blk)
    total = nb * nt
    i0 = 0
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        _drive_block(drv, common, times, i0, f0, m, nbuf, blk)
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            ax, ay = amp[0, i], amp[1, i]
            for jj in range(j, j + fe - f):
                ang[jj] = ay * nbuf[blk + jj]
                ang[blk + jj] = ax * nbuf[jj]
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        _sincos_block(ang, sn, cs, 2 * blk)
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            p = parent[i]
            a00, a01, a02, a03 = rest[i, 0], rest[i, 1], rest[i, 2], rest[i, 3]
            a10, a11, a12, a13 = rest[i, 4], rest[i, 5], rest[i, 6], rest[i, 7]
            a20, a21, a22, a23 = rest[i, 8], rest[i, 9], rest[i, 10], rest[i, 11]
            for ff in range(f, fe):
                jj = j + ff - f
                sy_, cy_ = sn[jj], cs[jj]
                sx_, cx_ = sn[blk + jj], cs[blk + jj]
                m00, m01, m02, m10, m11, m12, m20, m21, m22 = _rot_yx(
                    a00, a01, a02, a10, a11, a12, a20, a21, a22, sy_, cy_, sx_, cx_)
                o = out[i, ff]
                if p < 0:
                    o[0], o[1], o[2], o[3] = m00, m01, m02, a03
                    o[4], o[5], o[6], o[7] = m10, m11, m12, a13
                    o[8], o[9], o[10], o[11] = m20, m21, m22, a23
                else:
                    q = out[p, ff]
                    for r in range(3):
                        q0, q1, q2, q3 = q[4 * r], q[4 * r + 1], q[4 * r + 2], q[4 * r + 3]
                        o[4 * r] = q0 * m00 + q1 * m10 + q2 * m20
                        o[4 * r + 1] = q0 * m01 + q1 * m11 + q2 * m21
                        o[4 * r + 2] = q0 * m02 + q1 * m12 + q2 * m22
                        o[4 * r + 3] = q0 * a03 + q1 * a13 + q2 * a23 + q3
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        i0, f0 = _advance(i0, f0, m, nt)
        done += m


def _quat(m00, m01, m02, m10, m11, m12, m20, m21, m22):  # pragma: no cover - numba
    """:func:`leafwind.motion.quat_from_mat` of one 3×3: Shepperd's method (the largest
    of trace, m00, m11, m22, the first on ties), w ≥ 0, normalised; (x, y, z, w)."""
    tr = m00 + m11 + m22
    k = 0
    best = tr
    if m00 > best:
        k, best = 1, m00
    if m11 > best:
        k, best = 2, m11
    if m22 > best:
        k = 3
    if k == 0:
        s = math.sqrt(max(1.0 + tr, 1e-300)) * 2.0
        x, y, z, w = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
    elif k == 1:
        s = math.sqrt(max(1.0 + m00 - m11 - m22, 1e-300)) * 2.0
        x, y, z, w = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
    elif k == 2:
        s = math.sqrt(max(1.0 + m11 - m00 - m22, 1e-300)) * 2.0
        x, y, z, w = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
    else:
        s = math.sqrt(max(1.0 + m22 - m00 - m11, 1e-300)) * 2.0
        x, y, z, w = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    nrm = math.sqrt(x * x + y * y + z * z + w * w)
    return x / nrm, y / nrm, z / nrm, w / nrm


def _petiole(m00, m02, m03, m10, m12, m13, m20, m22, m23, sc,
             pl):  # pragma: no cover - compiled by numba
    """The straight petiole of a lamina at rows ``m`` (its 3×4, offset scaled by ``sc``):
    its rotation's quaternion (x, y, z, w; X the lamina's X made perpendicular to the
    petiole's Z) and its length ``ln`` (stretch ``ln / pl``), as :func:`_leaf_tracks`."""
    ex = m03 / sc + pl * m02
    ey = m13 / sc + pl * m12
    ez = m23 / sc + pl * m22
    ln = math.sqrt(ex * ex + ey * ey + ez * ez)
    zx, zy, zz = ex / ln, ey / ln, ez / ln
    d = m00 * zx + m10 * zy + m20 * zz
    xx, xy, xz = m00 - d * zx, m10 - d * zy, m20 - d * zz
    xn = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / xn, xy / xn, xz / xn
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    x, y, z, w = _quat(xx, yx, zx, xy, yy, zy, xz, yz, zz)
    return x, y, z, w, ln


def _lamina_tracks(lo, hi, times, drv, common, amp, fl_on, fdrv, famp, fpiv, lag, step,
                   io, scale, pl, lam_t, lam_r, pet_r, pet_s, has_bd,
                   bd_out):  # pragma: no cover - numba
    """The glTF leaf tracks of leaves ``lo:hi`` straight from the motion, rows ``i - io``
    of ``lam_t`` (n, T, 3), ``lam_r`` (n, T, 4), ``pet_r`` (n, T, 4), ``pet_s`` (n, T, 3):
    what :func:`_leaves` (``full``, ``local``) then :func:`_leaf_tracks` on ``local`` for
    the petiole and, with flutter on, :func:`_flutter` and :func:`_leaf_tracks` on
    ``local · F`` for the lamina give, the same operations in the same order (the same
    bits), in one pass with no (n, T, 4, 4) array: the blocks and helpers of
    :func:`_leaves`, then per leaf-frame ``local`` (:func:`_local_rot`), the petiole of
    ``local`` (:func:`_petiole`), the lamina ``local · F`` and the quaternions, each
    track's signs continuous. ``scale`` (L,): the leaves' sizes. With flutter on and
    ``has_bd``, also the blade's (bend, curl) into ``bd_out`` (n, T, 2), rows as above."""
    nt = times.size
    blk = _BLK
    nbuf = np.zeros(3 * blk)
    ang = np.zeros(5 * blk)
    sn = np.zeros(5 * blk)
    cs = np.zeros(5 * blk)
    dsp = np.zeros(2 * blk)
    fbd = np.zeros(2 * blk)
    nang = 5 * blk if fl_on else 3 * blk
    total = (hi - lo) * nt
    ax = ay = az = aw = 0.0  # the key before's quaternions, lamina and petiole
    bx = by = bz = bw_ = 0.0
    i0 = lo
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        _drive_block(drv, common, times, i0, f0, m, nbuf, blk)
        _angles_block(amp, nt, i0, f0, m, nbuf, ang, dsp, blk)
        if fl_on:
            _flutter_block(fdrv, famp, lag, step, times, i0, f0, m, ang, 3, fbd, blk,
                           has_bd)
        _sincos_block(ang, sn, cs, nang)
        i = i0
        f = f0
        for jj in range(m):
            row = i - io
            sc = scale[i]
            if fl_on and has_bd:
                bd_out[row, f, 0] = fbd[jj]
                bd_out[row, f, 1] = fbd[blk + jj]
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = _local_rot(
                sn[jj], cs[jj], sn[blk + jj], cs[blk + jj], sn[2 * blk + jj],
                cs[2 * blk + jj])
            r03, r13, r23 = dsp[jj], dsp[blk + jj], 0.0
            x, y, z, w, ln = _petiole(r00, r02, r03, r10, r12, r13, r20, r22, r23, sc, pl)
            if f > 0 and x * bx + y * by + z * bz + w * bw_ < 0.0:
                x, y, z, w = -x, -y, -z, -w
            pet_r[row, f, 0], pet_r[row, f, 1], pet_r[row, f, 2], pet_r[row, f, 3] = x, y, z, w
            bx, by, bz, bw_ = x, y, z, w
            stretch = ln / pl
            pet_s[row, f, 0] = sc
            pet_s[row, f, 1] = sc
            pet_s[row, f, 2] = sc * stretch
            if fl_on:  # local · F, as _flutter writes it
                fsx, fcx = sn[3 * blk + jj], cs[3 * blk + jj]
                fsz, fcz = sn[4 * blk + jj], cs[4 * blk + jj]
                pv = fpiv[i]
                f10, f11 = fcx * fsz, fcx * fcz
                f20, f21 = fsx * fsz, fsx * fcz
                t1 = fsx * pv
                t2 = pv * (1.0 - fcx)
                r00, r01, r02, r03 = (r00 * fcz + r01 * f10 + r02 * f20,
                                      r01 * f11 + r02 * f21 - r00 * fsz,
                                      r02 * fcx - r01 * fsx, r03 + r01 * t1 + r02 * t2)
                r10, r11, r12, r13 = (r10 * fcz + r11 * f10 + r12 * f20,
                                      r11 * f11 + r12 * f21 - r10 * fsz,
                                      r12 * fcx - r11 * fsx, r13 + r11 * t1 + r12 * t2)
                r20, r21, r22, r23 = (r20 * fcz + r21 * f10 + r22 * f20,
                                      r21 * f11 + r22 * f21 - r20 * fsz,
                                      r22 * fcx - r21 * fsx, r23 + r21 * t1 + r22 * t2)
            lam_t[row, f, 0] = r03
            lam_t[row, f, 1] = r13
            lam_t[row, f, 2] = r23
            x, y, z, w = _quat(r00, r01, r02, r10, r11, r12, r20, r21, r22)
            if f > 0 and x * ax + y * ay + z * az + w * aw < 0.0:
                x, y, z, w = -x, -y, -z, -w
            lam_r[row, f, 0], lam_r[row, f, 1], lam_r[row, f, 2], lam_r[row, f, 3] = x, y, z, w
            ax, ay, az, aw = x, y, z, w
            f += 1
            if f == nt:
                f = 0
                i += 1
        i0, f0 = _advance(i0, f0, m, nt)
        done += m


def _leaf_tracks(local, scale, pl, lam_t, lam_r, pet_r, pet_s):  # pragma: no cover
    """The glTF leaf tracks of ``local`` (n, T, 4, 4), as :func:`leafwind.export._bake.
    leaf_tracks` and ``quat_continuous`` define them: the lamina's translation and
    rotation, the straight petiole's rotation (its X the lamina's X made perpendicular)
    and scale ``(s, s, s · stretch)``; each rotation track's signs continuous (key k
    flipped when its dot with the kept key k − 1 is negative)."""
    n, nt = local.shape[0], local.shape[1]
    for i in range(n):
        sc = scale[i]
        ax = ay = az = aw = 0.0
        bx = by = bz = bw_ = 0.0
        for f in range(nt):
            m = local[i, f]
            lam_t[i, f, 0] = m[0, 3]
            lam_t[i, f, 1] = m[1, 3]
            lam_t[i, f, 2] = m[2, 3]
            x, y, z, w = _quat(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2],
                               m[2, 0], m[2, 1], m[2, 2])
            if f > 0 and x * ax + y * ay + z * az + w * aw < 0.0:
                x, y, z, w = -x, -y, -z, -w
            lam_r[i, f, 0], lam_r[i, f, 1], lam_r[i, f, 2], lam_r[i, f, 3] = x, y, z, w
            ax, ay, az, aw = x, y, z, w
            x, y, z, w, ln = _petiole(m[0, 0], m[0, 2], m[0, 3], m[1, 0], m[1, 2], m[1, 3],
                                      m[2, 0], m[2, 2], m[2, 3], sc, pl)
            if f > 0 and x * bx + y * by + z * bz + w * bw_ < 0.0:
                x, y, z, w = -x, -y, -z, -w
            pet_r[i, f, 0], pet_r[i, f, 1], pet_r[i, f, 2], pet_r[i, f, 3] = x, y, z, w
            bx, by, bz, bw_ = x, y, z, w
            stretch = ln / pl
            pet_s[i, f, 0] = sc
            pet_s[i, f, 1] = sc
            pet_s[i, f, 2] = sc * stretch


def _branch_locals(world, parent, t_out, r_out):  # pragma: no cover - compiled by numba
    """Each branch in its parent's frame from the branch frames ``world`` (B, T, 12; rows
    0-2): translation ``Rpᵀ·(t − tp)`` into ``t_out`` (B, T, 3) and the quaternion of
    ``Rpᵀ·R`` into ``r_out`` (B, T, 4), a root's own frame; each track's signs
    continuous (key k flipped when its dot with key k − 1 is negative), as
    ``leafwind.export._bake._bake_branches``' numpy reference and ``quat_continuous``."""
    nb, nt = world.shape[0], world.shape[1]
    for b in range(nb):
        p = parent[b]
        px = py = pz = pw = 0.0
        for f in range(nt):
            w = world[b, f]
            if p < 0:
                r00, r01, r02 = w[0], w[1], w[2]
                r10, r11, r12 = w[4], w[5], w[6]
                r20, r21, r22 = w[8], w[9], w[10]
                tx, ty, tz = w[3], w[7], w[11]
            else:
                q = world[p, f]
                r00 = q[0] * w[0] + q[4] * w[4] + q[8] * w[8]
                r01 = q[0] * w[1] + q[4] * w[5] + q[8] * w[9]
                r02 = q[0] * w[2] + q[4] * w[6] + q[8] * w[10]
                r10 = q[1] * w[0] + q[5] * w[4] + q[9] * w[8]
                r11 = q[1] * w[1] + q[5] * w[5] + q[9] * w[9]
                r12 = q[1] * w[2] + q[5] * w[6] + q[9] * w[10]
                r20 = q[2] * w[0] + q[6] * w[4] + q[10] * w[8]
                r21 = q[2] * w[1] + q[6] * w[5] + q[10] * w[9]
                r22 = q[2] * w[2] + q[6] * w[6] + q[10] * w[10]
                dx, dy, dz = w[3] - q[3], w[7] - q[7], w[11] - q[11]
                tx = q[0] * dx + q[4] * dy + q[8] * dz
                ty = q[1] * dx + q[5] * dy + q[9] * dz
                tz = q[2] * dx + q[6] * dy + q[10] * dz
            t_out[b, f, 0], t_out[b, f, 1], t_out[b, f, 2] = tx, ty, tz
            x, y, z, qw = _quat(r00, r01, r02, r10, r11, r12, r20, r21, r22)
            if f > 0 and x * px + y * py + z * pz + qw * pw < 0.0:
                x, y, z, qw = -x, -y, -z, -qw
            r_out[b, f, 0], r_out[b, f, 1], r_out[b, f, 2], r_out[b, f, 3] = x, y, z, qw
            px, py, pz, pw = x, y, z, qw


def _quats(m, q):  # pragma: no cover - compiled by numba
    """``q[j] = quat_from_mat(m[j])`` for (N, 4, 4) → (N, 4) (x, y, z, w), w ≥ 0."""
    for j in range(m.shape[0]):
        a = m[j]
        q[j, 0], q[j, 1], q[j, 2], q[j, 3] = _quat(a[0, 0], a[0, 1], a[0, 2], a[1, 0],
                                                   a[1, 1], a[1, 2], a[2, 0], a[2, 1],
                                                   a[2, 2])


def _sincos_array(x, s, c):  # pragma: no cover - compiled by numba
    for i in range(x.size):
        s[i], c[i] = _sincos(x[i])


_HELPERS = {"_sincos": _sincos, "_cubic": _cubic, "_gust": _gust,
            "_sincos_block": _sincos_block, "_quat": _quat, "_advance": _advance,
            "_drive_block": _drive_block, "_angles_block": _angles_block,
            "_flutter_block": _flutter_block, "_rot_yx": _rot_yx,
            "_local_rot": _local_rot, "_petiole": _petiole}
def _build(numba):
    opts = JIT_OPTIONS
    # The helpers are compiled first and rebound in this module's globals, so that the
    # kernels (typed lazily, on their first call) see the compiled versions.
    glb = globals()
    for name, fn in _HELPERS.items():
        glb[name] = numba.njit(**opts)(fn)
    return {
        "leaves": numba.njit(**opts)(_leaves),
        "leaf_tracks": numba.njit(**opts)(_leaf_tracks),
        "lamina_tracks": numba.njit(**opts)(_lamina_tracks),
        "quats": numba.njit(**opts)(_quats),
        "branch_locals": numba.njit(**opts)(_branch_locals),
        "branches": numba.njit(**opts)(_branches),
        "flutter": numba.njit(**opts)(_flutter),
        "sincos": numba.njit(**opts)(_sincos_array),
    }


_KERNELS = LazyKernel(_build)


def get_kernels() -> dict | None:
    """The compiled kernels (compiled on first call), or None without numba / with
    ``LEAFWIND_NO_JIT=1``."""
    return _KERNELS.get()
