"""Compiled kernels of the world-pose update (numba), used by :mod:`.engine`.

One fused loop over leaves × frames: per leaf-frame the three noise drives are read (own
bank channel and the gust field's two lattice nodes as cubic gathers with the mixing
weights folded into the coefficients, plus the per-frame common term), eqs. (9)-(13)
applied, the three axis rotations applied to the attachment's columns, the result
composed with the branch's world pose and the 4×4 written straight into the output; no
temporaries. The branches get the same treatment (sway, then the hierarchy in parent-first order).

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


def _leaves(lo, hi, times, coef, base, size, rate, off, gbase, gsize, grate, goff, gmix,
            has_gust, common, pow2, amp, att, bidx, bw, out):  # pragma: no cover - numba
    """World poses of leaves ``lo:hi`` into ``out`` (L, T, 4, 4).

    Per axis k (X, Y, R): own read ``coef[base[k, i] + seg]`` at ``t·rate[k, i] + off[k, i]``
    (samples), the gust field (if ``has_gust[k]``: nodes ``gbase[k, :, i]`` blended by
    ``gmix[k, :, i]``) at ``t·grate[k] + goff[k, i]``, plus
    ``common[k, f]``. ``amp`` (6, L): WX WY WR DX DY a. ``att`` (L, 12): attachment rows
    0-2. ``bw`` (B, T, 12): branch world rows 0-2.

    The (leaf, frame) pairs run in blocks of ``_BLK`` (leaf-major, so a block spans whole
    or partial frame runs of consecutive leaves): noise and angles first (gathers), then
    every sin/cos of the block in one vectorised loop, then rotations, composition and
    the stores.
    """
    nt = times.size
    blk = _BLK
    ang = np.zeros(3 * blk)
    sn = np.zeros(3 * blk)
    cs = np.zeros(3 * blk)
    disp = np.zeros(2 * blk)
    gx, gy, gr = has_gust[0], has_gust[1], has_gust[2]
    gzx, gzy, gzr = gsize[0], gsize[1], gsize[2]
    gmx, gmy, gmr = gzx - 1, gzy - 1, gzr - 1
    grx, gry, grr = grate[0], grate[1], grate[2]
    total = (hi - lo) * nt
    i0 = lo
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        # Pass 1: noise, eqs. (9)-(13).
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            bx0, by0, br0 = base[0, i], base[1, i], base[2, i]
            zx, zy, zr = size[0, i], size[1, i], size[2, i]
            mx, my, mr = zx - 1, zy - 1, zr - 1
            rx, ry, rr = rate[0, i], rate[1, i], rate[2, i]
            ox, oy, orr = off[0, i], off[1, i], off[2, i]
            gox, goy, gor = goff[0, i], goff[1, i], goff[2, i]
            gbx, gby, gbr = gbase[0, :, i], gbase[1, :, i], gbase[2, :, i]
            gwx, gwy, gwr = gmix[0, :, i], gmix[1, :, i], gmix[2, :, i]
            wx, wy, wr = amp[0, i], amp[1, i], amp[2, i]
            dx, dy, a = amp[3, i], amp[4, i], amp[5, i]
            for ff in range(f, fe):
                t = times[ff]
                nx = _cubic(coef, bx0, mx, zx, pow2, t * rx + ox) + common[0, ff]
                ny = _cubic(coef, by0, my, zy, pow2, t * ry + oy) + common[1, ff]
                nr = _cubic(coef, br0, mr, zr, pow2, t * rr + orr) + common[2, ff]
                if gx:
                    nx += _gust(coef, gbx[0], gbx[1], gwx[0], gwx[1], gmx, gzx, pow2,
                                t * grx + gox)
                if gy:
                    ny += _gust(coef, gby[0], gby[1], gwy[0], gwy[1], gmy, gzy, pow2,
                                t * gry + goy)
                if gr:
                    nr += _gust(coef, gbr[0], gbr[1], gwr[0], gwr[1], gmr, gzr, pow2,
                                t * grr + gor)
                jj = j + ff - f
                thx = wx * nx                        # (9)
                ang[jj] = wy * ny                    # (10)
                ang[blk + jj] = thx
                ang[2 * blk + jj] = wr * nr + a * thx   # (13)
                disp[jj] = dx * nx                   # (11)
                disp[blk + jj] = dy * ny             # (12)
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        # Pass 2: every sin/cos of the block.
        _sincos_block(ang, sn, cs, 3 * blk)
        # Pass 3: attachment · T(SX, SY, 0) · R_Y · R_X · R_Z, by columns (R_Y mixes z, x;
        # R_X mixes y, z; R_Z mixes x, y), then branch · that, stored.
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            a00, a01, a02, a03 = att[i, 0], att[i, 1], att[i, 2], att[i, 3]
            a10, a11, a12, a13 = att[i, 4], att[i, 5], att[i, 6], att[i, 7]
            a20, a21, a22, a23 = att[i, 8], att[i, 9], att[i, 10], att[i, 11]
            bb = bw[bidx[i]]
            o = out[i]
            for ff in range(f, fe):
                jj = j + ff - f
                sy_, cy_ = sn[jj], cs[jj]
                sx_, cx_ = sn[blk + jj], cs[blk + jj]
                sr_, cr_ = sn[2 * blk + jj], cs[2 * blk + jj]
                sxd = disp[jj]
                syd = disp[blk + jj]
                m00 = a00 * cy_ - a02 * sy_
                m02 = a02 * cy_ + a00 * sy_
                m10 = a10 * cy_ - a12 * sy_
                m12 = a12 * cy_ + a10 * sy_
                m20 = a20 * cy_ - a22 * sy_
                m22 = a22 * cy_ + a20 * sy_
                m01 = a01 * cx_ + m02 * sx_
                m02 = m02 * cx_ - a01 * sx_
                m11 = a11 * cx_ + m12 * sx_
                m12 = m12 * cx_ - a11 * sx_
                m21 = a21 * cx_ + m22 * sx_
                m22 = m22 * cx_ - a21 * sx_
                n00 = m00 * cr_ + m01 * sr_
                n01 = m01 * cr_ - m00 * sr_
                n10 = m10 * cr_ + m11 * sr_
                n11 = m11 * cr_ - m10 * sr_
                n20 = m20 * cr_ + m21 * sr_
                n21 = m21 * cr_ - m20 * sr_
                v0 = a00 * sxd + a01 * syd + a03
                v1 = a10 * sxd + a11 * syd + a13
                v2 = a20 * sxd + a21 * syd + a23
                q = bb[ff]
                w = o[ff]
                for r in range(3):
                    q0, q1, q2, q3 = q[4 * r], q[4 * r + 1], q[4 * r + 2], q[4 * r + 3]
                    w[r, 0] = q0 * n00 + q1 * n10 + q2 * n20
                    w[r, 1] = q0 * n01 + q1 * n11 + q2 * n21
                    w[r, 2] = q0 * m02 + q1 * m12 + q2 * m22
                    w[r, 3] = q0 * v0 + q1 * v1 + q2 * v2 + q3
                w[3, 0] = 0.0
                w[3, 1] = 0.0
                w[3, 2] = 0.0
                w[3, 3] = 1.0
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        i0 = i
        f0 = f
        done += m


def _leaves_full(lo, hi, times, coef, base, size, rate, off, gbase, gsize, grate, goff,
                 gmix, has_gust, common, pow2, amp, att, bidx, bw, io, fo, noise, angles, disp,
                 local, world, has_base, bases):  # pragma: no cover - compiled by numba
    """Every array of :class:`~leafwind.motion.Poses` for leaves ``lo:hi``, written at
    rows ``i - io`` and frames ``fo + f`` of the outputs: ``noise`` (L', 3, T'), ``angles``
    (L', T', 3), ``disp`` (L', T', 2), ``local``, ``world`` and (if ``has_base``) ``bases``
    (L', T', 4, 4).

    The same blocks as :func:`_leaves` (noise and angles, every sin/cos of the block, then
    the matrices), with each intermediate stored: ``local`` entry by entry as
    :func:`leafwind.motion.leaf.mat_leaf_local` writes it, ``base = branch · attachment``
    and ``world = base · local`` as 3×4 products.
    """
    nt = times.size
    blk = _BLK
    ang = np.zeros(3 * blk)
    sn = np.zeros(3 * blk)
    cs = np.zeros(3 * blk)
    dsp = np.zeros(2 * blk)
    gx, gy, gr = has_gust[0], has_gust[1], has_gust[2]
    gzx, gzy, gzr = gsize[0], gsize[1], gsize[2]
    gmx, gmy, gmr = gzx - 1, gzy - 1, gzr - 1
    grx, gry, grr = grate[0], grate[1], grate[2]
    total = (hi - lo) * nt
    i0 = lo
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            bx0, by0, br0 = base[0, i], base[1, i], base[2, i]
            zx, zy, zr = size[0, i], size[1, i], size[2, i]
            mx, my, mr = zx - 1, zy - 1, zr - 1
            rx, ry, rr = rate[0, i], rate[1, i], rate[2, i]
            ox, oy, orr = off[0, i], off[1, i], off[2, i]
            gox, goy, gor = goff[0, i], goff[1, i], goff[2, i]
            gbx, gby, gbr = gbase[0, :, i], gbase[1, :, i], gbase[2, :, i]
            gwx, gwy, gwr = gmix[0, :, i], gmix[1, :, i], gmix[2, :, i]
            wx, wy, wr = amp[0, i], amp[1, i], amp[2, i]
            dx, dy, a = amp[3, i], amp[4, i], amp[5, i]
            nz = noise[i - io]
            an = angles[i - io]
            di = disp[i - io]
            for ff in range(f, fe):
                t = times[ff]
                nx = _cubic(coef, bx0, mx, zx, pow2, t * rx + ox) + common[0, ff]
                ny = _cubic(coef, by0, my, zy, pow2, t * ry + oy) + common[1, ff]
                nr = _cubic(coef, br0, mr, zr, pow2, t * rr + orr) + common[2, ff]
                if gx:
                    nx += _gust(coef, gbx[0], gbx[1], gwx[0], gwx[1], gmx, gzx, pow2,
                                t * grx + gox)
                if gy:
                    ny += _gust(coef, gby[0], gby[1], gwy[0], gwy[1], gmy, gzy, pow2,
                                t * gry + goy)
                if gr:
                    nr += _gust(coef, gbr[0], gbr[1], gwr[0], gwr[1], gmr, gzr, pow2,
                                t * grr + gor)
                jj = j + ff - f
                g = fo + ff
                nz[0, g] = nx
                nz[1, g] = ny
                nz[2, g] = nr
                thx = wx * nx                        # (9)
                thy = wy * ny                        # (10)
                thr = wr * nr + a * thx              # (13)
                an[g, 0] = thx
                an[g, 1] = thy
                an[g, 2] = thr
                ang[jj] = thy
                ang[blk + jj] = thx
                ang[2 * blk + jj] = thr
                sxd = dx * nx                        # (11)
                syd = dy * ny                        # (12)
                di[g, 0] = sxd
                di[g, 1] = syd
                dsp[jj] = sxd
                dsp[blk + jj] = syd
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        _sincos_block(ang, sn, cs, 3 * blk)
        i = i0
        f = f0
        j = 0
        while j < m:
            fe = min(nt, f + m - j)
            a00, a01, a02, a03 = att[i, 0], att[i, 1], att[i, 2], att[i, 3]
            a10, a11, a12, a13 = att[i, 4], att[i, 5], att[i, 6], att[i, 7]
            a20, a21, a22, a23 = att[i, 8], att[i, 9], att[i, 10], att[i, 11]
            bb = bw[bidx[i]]
            lo_ = local[i - io]
            wo = world[i - io]
            for ff in range(f, fe):
                jj = j + ff - f
                g = fo + ff
                sy_, cy_ = sn[jj], cs[jj]
                sx_, cx_ = sn[blk + jj], cs[blk + jj]
                sr_, cr_ = sn[2 * blk + jj], cs[2 * blk + jj]
                sysx = sy_ * sx_
                cysx = cy_ * sx_
                l00 = sysx * sr_ + cy_ * cr_
                l01 = sysx * cr_ - cy_ * sr_
                l02 = sy_ * cx_
                l10 = cx_ * sr_
                l11 = cx_ * cr_
                l12 = -sx_
                l20 = cysx * sr_ - sy_ * cr_
                l21 = cysx * cr_ + sy_ * sr_
                l22 = cy_ * cx_
                l03 = dsp[jj]
                l13 = dsp[blk + jj]
                w = lo_[g]
                w[0, 0], w[0, 1], w[0, 2], w[0, 3] = l00, l01, l02, l03
                w[1, 0], w[1, 1], w[1, 2], w[1, 3] = l10, l11, l12, l13
                w[2, 0], w[2, 1], w[2, 2], w[2, 3] = l20, l21, l22, 0.0
                w[3, 0], w[3, 1], w[3, 2], w[3, 3] = 0.0, 0.0, 0.0, 1.0
                q = bb[ff]
                o = wo[g]
                for r in range(3):
                    q0, q1, q2, q3 = q[4 * r], q[4 * r + 1], q[4 * r + 2], q[4 * r + 3]
                    b0 = q0 * a00 + q1 * a10 + q2 * a20
                    b1 = q0 * a01 + q1 * a11 + q2 * a21
                    b2 = q0 * a02 + q1 * a12 + q2 * a22
                    b3 = q0 * a03 + q1 * a13 + q2 * a23 + q3
                    if has_base:
                        e = bases[i - io, g]
                        e[r, 0], e[r, 1], e[r, 2], e[r, 3] = b0, b1, b2, b3
                    o[r, 0] = b0 * l00 + b1 * l10 + b2 * l20
                    o[r, 1] = b0 * l01 + b1 * l11 + b2 * l21
                    o[r, 2] = b0 * l02 + b1 * l12 + b2 * l22
                    o[r, 3] = b0 * l03 + b1 * l13 + b3
                o[3, 0], o[3, 1], o[3, 2], o[3, 3] = 0.0, 0.0, 0.0, 1.0
                if has_base:
                    e = bases[i - io, g]
                    e[3, 0], e[3, 1], e[3, 2], e[3, 3] = 0.0, 0.0, 0.0, 1.0
            j += fe - f
            f = fe
            if f == nt:
                f = 0
                i += 1
        i0 = i
        f0 = f
        done += m


def _flutter(lo, hi, times, coef, base, size, rate, off, pow2, amp, lag, step, pivot, io,
             fo, world, fl, bd, has_out):  # pragma: no cover - compiled by numba
    """``world ← world · F`` for leaves ``lo:hi`` (rows ``i - io``, frames ``fo + f``):
    :class:`leafwind.motion.flutter.FlutterSet`'s angles (χ, ψ) and bend (bend, curl),
    written to ``fl`` and ``bd`` (L', T', 2) if ``has_out``. Drives 0 pitch, 1 twist,
    2 curl; ``amp`` (4, L): P, Q, B, C. Pitch and twist read the increment of their drive
    over ``step`` seconds, ``(N(t) − N(t − step)) / 2``. Blocks of leaf-frames as in
    :func:`_leaves`: the angles first, their sin/cos in one vectorised pass, then the
    products."""
    nt = times.size
    blk = _BLK
    ang = np.zeros(2 * blk)
    sn = np.zeros(2 * blk)
    cs = np.zeros(2 * blk)
    total = (hi - lo) * nt
    i0 = lo
    f0 = 0
    done = 0
    while done < total:
        m = min(blk, total - done)
        i = i0
        f = f0
        for jj in range(m):
            t = times[f]
            b0, z0, r0, o0 = base[0, i], size[0, i], rate[0, i], off[0, i]
            b1, z1, r1, o1 = base[1, i], size[1, i], rate[1, i], off[1, i]
            ang[jj] = amp[0, i] * (0.5 * (
                _cubic(coef, b0, z0 - 1, z0, pow2, t * r0 + o0)
                - _cubic(coef, b0, z0 - 1, z0, pow2, (t - step) * r0 + o0)))
            ang[blk + jj] = amp[1, i] * (0.5 * (
                _cubic(coef, b1, z1 - 1, z1, pow2, t * r1 + o1)
                - _cubic(coef, b1, z1 - 1, z1, pow2, (t - step) * r1 + o1)))
            if has_out:
                g = fo + f
                fl[i - io, g, 0] = ang[jj]
                fl[i - io, g, 1] = ang[blk + jj]
                tl = t - lag
                bd[i - io, g, 0] = -amp[2, i] * (0.5 * (
                    _cubic(coef, b0, z0 - 1, z0, pow2, tl * r0 + o0)
                    - _cubic(coef, b0, z0 - 1, z0, pow2, (tl - step) * r0 + o0)))
                b2, z2 = base[2, i], size[2, i]
                bd[i - io, g, 1] = amp[3, i] * (0.5 + 0.5 * _cubic(
                    coef, b2, z2 - 1, z2, pow2, t * rate[2, i] + off[2, i]))
            f += 1
            if f == nt:
                f = 0
                i += 1
        _sincos_block(ang, sn, cs, 2 * blk)
        i = i0
        f = f0
        for jj in range(m):
            sx, cx = sn[jj], cs[jj]
            sz, cz = sn[blk + jj], cs[blk + jj]
            pv = pivot[i]
            f10, f11 = cx * sz, cx * cz
            f20, f21 = sx * sz, sx * cz
            t1 = sx * pv
            t2 = pv * (1.0 - cx)
            w = world[i - io, fo + f]
            for r in range(3):
                q0, q1, q2 = w[r, 0], w[r, 1], w[r, 2]
                w[r, 0] = q0 * cz + q1 * f10 + q2 * f20
                w[r, 1] = q1 * f11 + q2 * f21 - q0 * sz
                w[r, 2] = q2 * cx - q1 * sx
                w[r, 3] = w[r, 3] + q1 * t1 + q2 * t2
            f += 1
            if f == nt:
                f = 0
                i += 1
        i0 = i
        f0 = f
        done += m


def _branches(times, coef, base, size, rate, off, gbase, gsize, grate, goff, gmix,
              has_gust, common, pow2, amp, rest, parent, out):  # pragma: no cover - numba
    """World poses of every branch, ``out`` (B, T, 12): rest · R_Y(φY) · R_X(φX), composed
    with the parent's (parents come first). Axis 0 = X sway, 1 = Y; ``amp`` (2, B)."""
    nb = parent.size
    nt = times.size
    for b in range(nb):
        p = parent[b]
        a00, a01, a02, a03 = rest[b, 0], rest[b, 1], rest[b, 2], rest[b, 3]
        a10, a11, a12, a13 = rest[b, 4], rest[b, 5], rest[b, 6], rest[b, 7]
        a20, a21, a22, a23 = rest[b, 8], rest[b, 9], rest[b, 10], rest[b, 11]
        for f in range(nt):
            t = times[f]
            nx = _cubic(coef, base[0, b], size[0, b] - 1, size[0, b], pow2,
                        t * rate[0, b] + off[0, b]) + common[0, f]
            ny = _cubic(coef, base[1, b], size[1, b] - 1, size[1, b], pow2,
                        t * rate[1, b] + off[1, b]) + common[1, f]
            if has_gust[0]:
                nx += _gust(coef, gbase[0, 0, b], gbase[0, 1, b], gmix[0, 0, b],
                            gmix[0, 1, b], gsize[0] - 1, gsize[0], pow2,
                            t * grate[0] + goff[0, b])
            if has_gust[1]:
                ny += _gust(coef, gbase[1, 0, b], gbase[1, 1, b], gmix[1, 0, b],
                            gmix[1, 1, b], gsize[1] - 1, gsize[1], pow2,
                            t * grate[1] + goff[1, b])
            sy_, cy_ = _sincos(amp[1, b] * ny)
            sx_, cx_ = _sincos(amp[0, b] * nx)
            m00 = a00 * cy_ - a02 * sy_
            m02 = a02 * cy_ + a00 * sy_
            m10 = a10 * cy_ - a12 * sy_
            m12 = a12 * cy_ + a10 * sy_
            m20 = a20 * cy_ - a22 * sy_
            m22 = a22 * cy_ + a20 * sy_
            m01 = a01 * cx_ + m02 * sx_
            m02 = m02 * cx_ - a01 * sx_
            m11 = a11 * cx_ + m12 * sx_
            m12 = m12 * cx_ - a11 * sx_
            m21 = a21 * cx_ + m22 * sx_
            m22 = m22 * cx_ - a21 * sx_
            o = out[b, f]
            if p < 0:
                o[0], o[1], o[2], o[3] = m00, m01, m02, a03
                o[4], o[5], o[6], o[7] = m10, m11, m12, a13
                o[8], o[9], o[10], o[11] = m20, m21, m22, a23
            else:
                q = out[p, f]
                for r in range(3):
                    q0, q1, q2, q3 = q[4 * r], q[4 * r + 1], q[4 * r + 2], q[4 * r + 3]
                    o[4 * r] = q0 * m00 + q1 * m10 + q2 * m20
                    o[4 * r + 1] = q0 * m01 + q1 * m11 + q2 * m21
                    o[4 * r + 2] = q0 * m02 + q1 * m12 + q2 * m22
                    o[4 * r + 3] = q0 * a03 + q1 * a13 + q2 * a23 + q3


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
            ex = m[0, 3] / sc + pl * m[0, 2]
            ey = m[1, 3] / sc + pl * m[1, 2]
            ez = m[2, 3] / sc + pl * m[2, 2]
            ln = math.sqrt(ex * ex + ey * ey + ez * ez)
            zx, zy, zz = ex / ln, ey / ln, ez / ln
            d = m[0, 0] * zx + m[1, 0] * zy + m[2, 0] * zz
            xx, xy, xz = m[0, 0] - d * zx, m[1, 0] - d * zy, m[2, 0] - d * zz
            xn = math.sqrt(xx * xx + xy * xy + xz * xz)
            xx, xy, xz = xx / xn, xy / xn, xz / xn
            yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
            x, y, z, w = _quat(xx, yx, zx, xy, yy, zy, xz, yz, zz)
            if f > 0 and x * bx + y * by + z * bz + w * bw_ < 0.0:
                x, y, z, w = -x, -y, -z, -w
            pet_r[i, f, 0], pet_r[i, f, 1], pet_r[i, f, 2], pet_r[i, f, 3] = x, y, z, w
            bx, by, bz, bw_ = x, y, z, w
            stretch = ln / pl
            pet_s[i, f, 0] = sc
            pet_s[i, f, 1] = sc
            pet_s[i, f, 2] = sc * stretch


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
            "_sincos_block": _sincos_block, "_quat": _quat}
def _build(numba):
    opts = JIT_OPTIONS
    # The helpers are compiled first and rebound in this module's globals, so that the
    # kernels (typed lazily, on their first call) see the compiled versions.
    glb = globals()
    for name, fn in _HELPERS.items():
        glb[name] = numba.njit(**opts)(fn)
    return {
        "leaves": numba.njit(**opts)(_leaves),
        "leaves_full": numba.njit(**opts)(_leaves_full),
        "leaf_tracks": numba.njit(**opts)(_leaf_tracks),
        "quats": numba.njit(**opts)(_quats),
        "branches": numba.njit(**opts)(_branches),
        "flutter": numba.njit(**opts)(_flutter),
        "sincos": numba.njit(**opts)(_sincos_array),
    }


_KERNELS = LazyKernel(_build)


def get_kernels() -> dict | None:
    """The compiled kernels (compiled on first call), or None without numba / with
    ``LEAFWIND_NO_JIT=1``."""
    return _KERNELS.get()
