"""The paper's leaf motion: equations (9)-(13) in the leaf's local frame.

Three bounded 1/f^β noise values NX, NY, NR (|N| ≤ 1) drive

.. math::

    θ_X = W_X N_X,\\quad θ_Y = W_Y N_Y,\\quad S_X = D_X N_X,\\quad S_Y = D_Y N_Y,
    \\quad θ_R = W_R N_R + a\\,θ_X

and the leaf's local transform (``docs/conventions.md``, "Rotation order") is

.. math::

    \\mathrm{local}(t) = T(S_X, S_Y, 0)\\; R_Y(θ_Y)\\; R_X(θ_X)\\; R_Z(θ_R)

It moves the lamina; the petiole's base stays at the origin (see :mod:`.petiole`).

Everything is vectorised over leaves: amplitudes are arrays of shape ``(L,)`` and the
noise of each axis comes from a :class:`ChannelDrive` (a small bank of noise channels,
each leaf reading one of them at its own time offset), so 10^6 leaves need no Python loop
per leaf or per frame.

References
----------
Lin Yanmei, He Dongjian, "Research on natural movement simulation of leaf based on noise",
eqs. (9)-(13). Ota et al., "1/f^β noise-based real-time animation of trees swaying in
wind fields" (CGI 2003), for the helix-angle coupling ``a``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._validate import check_choice, check_int, check_real
from leafwind.errors import MotionError
from leafwind.noise._params import PHASE_MAX

__all__ = [
    "AXES",
    "ChannelDrive",
    "ChannelSpec",
    "LeafMotion",
    "LeafMotionParams",
    "LeafSet",
    "leaf_local_transforms",
    "mat_leaf_local",
]

AXES = ("x", "y", "r")
METHODS = ("mpd", "sra", "spectral", "exact")


@dataclass(frozen=True)
class ChannelSpec:
    """One noise channel's parameters (paper §4: β, period and phase per channel).

    Attributes
    ----------
    beta : float
        Spectral exponent, 1 < β < 3; larger is gentler (finding 1).
    period : float
        Seconds of one realisation (its lowest frequency is 1/period): the loop, or for
        an anchored channel the path from rest.
    phase : float
        Time offset into the realisation, seconds.
    seed : int
        Seed of the realisation.
    method : str
        Noise generator: ``"mpd"`` (the paper's), ``"sra"``, ``"spectral"`` or ``"exact"``.
    rate : float
        Least samples per second of the channel's table; the motion's fastest content is
        about rate/2. The default 8 (up to ~4 Hz) reads as a leaf in a breeze; at 32 the
        content reached past the 15 Hz that 30 fps video can show and the tip reversed
        direction on 45 % of frames, which reads as vibration.
    anchored : bool
        The paper's reading of phase: raw fBm anchored at rest at ``t + phase = 0``,
        not centred, not looped (:class:`leafwind.noise.NoiseChannel`). In a rig every
        leaf then reads its path from t + phase, with no random per-leaf offset, from up
        to 64 realisations interleaved over the leaves.
    """

    beta: float = 2.0
    period: float = 8.0
    phase: float = 0.0
    seed: int = 0
    method: str = "mpd"
    rate: float = 8.0
    anchored: bool = False

    def __post_init__(self) -> None:
        check_real("beta", self.beta, lo=1.0, hi=3.0, lo_open=True, hi_open=True,
                   error=MotionError)
        check_real("period", self.period, lo=0.0, lo_open=True, error=MotionError)
        check_real("phase", self.phase, lo=-PHASE_MAX, hi=PHASE_MAX, error=MotionError)
        check_int("seed", self.seed, lo=0, error=MotionError)
        check_choice("method", self.method, METHODS, error=MotionError)
        check_real("rate", self.rate, lo=0.0, lo_open=True, error=MotionError)
        if not isinstance(self.anchored, bool):
            raise MotionError(param="anchored", value=self.anchored, allowed="True or False")

    def channel(self) -> Any:
        """The :class:`leafwind.noise.NoiseChannel` this spec describes."""
        from leafwind.noise import NoiseChannel

        return NoiseChannel(beta=self.beta, period=self.period, phase=self.phase,
                            rate=self.rate, method=self.method, seed=self.seed,
                            anchored=self.anchored)


# Defaults for a Cornus walteri leaf (lamina ~9 cm, petiole ~3 cm) in a breeze: the three
# channels get different β, period and phase (finding 2); the twist channel is the most
# lively, the vertical one the smoothest.
_DEFAULT_X = ChannelSpec(beta=2.0, period=6.0, phase=0.0, seed=1)
_DEFAULT_Y = ChannelSpec(beta=2.3, period=8.0, phase=1.3, seed=2)
_DEFAULT_R = ChannelSpec(beta=1.8, period=5.0, phase=0.7, seed=3)


@dataclass(frozen=True)
class LeafMotionParams:
    """One leaf's motion parameters: equations (9)-(13).

    Attributes
    ----------
    wx, wy, wr : float
        Maximum rotations about X (across), Y (normal) and the petiole Z, radians.
    dx, dy : float
        Maximum displacements along X and Y, metres.
    a : float
        Helix-angle coupling of the petiole twist to the X rotation, eq. (13).
    x, y, r : ChannelSpec
        The noise channels NX, NY, NR.
    """

    wx: float = 0.30
    wy: float = 0.20
    wr: float = 0.35
    dx: float = 0.004
    dy: float = 0.006
    a: float = 0.5
    x: ChannelSpec = field(default=_DEFAULT_X)
    y: ChannelSpec = field(default=_DEFAULT_Y)
    r: ChannelSpec = field(default=_DEFAULT_R)

    def __post_init__(self) -> None:
        for name in ("wx", "wy", "wr"):
            check_real(name, getattr(self, name), lo=0.0, hi=math.pi, error=MotionError)
        for name in ("dx", "dy"):
            check_real(name, getattr(self, name), lo=0.0, error=MotionError)
        check_real("a", self.a, lo=-10.0, hi=10.0, error=MotionError)
        for name in AXES:
            if not isinstance(getattr(self, name), ChannelSpec):
                raise MotionError(param=name, value=getattr(self, name), allowed="a ChannelSpec")

    def with_(self, **changes: Any) -> LeafMotionParams:
        """A copy with ``changes`` applied (validated)."""
        return replace(self, **changes)


def _leaf_array(name: str, value: ArrayLike, n: int, *, lo: float | None = None,
                hi: float | None = None) -> NDArray[np.float64]:
    v = np.asarray(value, dtype=np.float64)
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,):
        raise MotionError(param=name, value=f"shape {v.shape}",
                          allowed=f"a scalar or of shape ({n},)")
    if not np.all(np.isfinite(v)):
        raise MotionError(param=name, value=float(v[~np.isfinite(v)][0]), allowed="finite")
    if lo is not None and v.min() < lo:
        raise MotionError(param=name, value=float(v.min()), allowed=f"≥ {lo:g}")
    if hi is not None and v.max() > hi:
        raise MotionError(param=name, value=float(v.max()), allowed=f"≤ {hi:g}")
    return v


class ChannelDrive:
    """The noise of one axis for ``L`` leaves (or branches), bounded by 1.

    Leaf ``i`` reads channel ``index[i]`` of ``bank`` at time ``t + offset[i]`` (its own
    flutter), a ``common`` channel at ``t`` shared by all (the sync), and the gust field
    at ``t − delay[i]`` (the gust reaching it late by its position along the wind over
    the speed). They are mixed convexly,

    ``N = (1 − g)·[(1 − s)·own + s·common] + g·gust``,

    with ``s = common_weight`` and ``g = gust_weight``, so ``|N| ≤ 1`` still holds. The
    gust is a lattice of ``K`` channels across the wind: leaf ``i`` sits between nodes
    ``n = gust_node[i]`` and ``(n + 1) mod K`` at fraction ``f = gust_frac[i]`` and reads
    ``gust = (1 − f)·G_n(t − delay[i]) + f·G_(n+1)(t − delay[i])`` (bounded by 1; one
    channel, ``K = 1``, is the old single travelling gust).

    Parameters
    ----------
    bank : sequence of NoiseChannel
        ``K ≥ 1`` channels. A bank of a few channels read at random offsets gives 10^6
        leaves independent-looking noise at the cost of K tables.
    index : array_like of int, shape (L,)
        Which bank channel each leaf reads.
    offset : array_like of float, shape (L,)
        Each leaf's time offset, seconds (added to the channel's own phase).
    gust : NoiseChannel or sequence of NoiseChannel, optional
        The gust channel, or the ``K`` nodes of the gust lattice (:mod:`.wind`).
    gust_weight : float
        Mixing weight ``w`` in [0, 1] of the gust.
    delay : array_like of float, shape (L,)
        Gust arrival delay of each leaf, seconds.
    gust_node : array_like of int, shape (L,), optional
        The lattice node below each leaf (default 0).
    gust_frac : array_like of float, shape (L,), optional
        Each leaf's fraction of the way to the next node, in [0, 1) (default 0).
    common : NoiseChannel, optional
        The channel every leaf shares (read at ``t``, no offset).
    common_weight : float
        Its weight ``s`` in [0, 1]: 0 independent leaves, 1 all in phase.

    Notes
    -----
    Why the mix is not renormalised (``Σ w_i N_i / sqrt(Σ w_i²)`` then a ``tanh``, or
    ``tanh(Σ w_i atanh(N_i) / sqrt(Σ w_i²))``, which is exact for one channel), measured on
    a 400-leaf canopy, X axis, gentle breeze:

    - Only the sync mix lowers the spread: std 0.27 against 0.37 for the own channel at
      g = 0.2, s = 0.3. The gust channel (period ≥ 32 s, β 2.6) already has more variance
      than a leaf's (variance grows like period^(β−1)), so the gust mix alone is 0.89× at
      g = 0.2 and 1.11× at g = 0.5.
    - ``sqrt(Σ w²)`` assumes equal variances, so with the gust it overshoots: at g = 0.45
      the renormalised N spends 5 % of the time past |N| = 0.9, where the limiter flattens
      the peaks (std 0.37 → 0.64); a fair renormalisation needs each channel's RMS.
    - The mix is linear on purpose: :class:`~leafwind.motion.engine.DriveReader` folds the
      weights into the table coefficients (one cubic read per channel), and the renderer's
      shader and the viewer repeat it. A ``tanh``/``atanh`` mix costs a transcendental per
      read in the pose update, against its ≤ 5× ``np.copyto`` budget, and must change in
      every copy at once to keep the GPU and CPU poses equal.
    """

    def __init__(self, bank: Any, index: ArrayLike, offset: ArrayLike, *, gust: Any = None,
                 gust_weight: float = 0.0, delay: ArrayLike | None = None,
                 common: Any = None, common_weight: float = 0.0,
                 gust_node: ArrayLike | None = None,
                 gust_frac: ArrayLike | None = None) -> None:
        bank = tuple(bank) if isinstance(bank, list | tuple) else (bank,)
        if not bank:
            raise MotionError("bank must hold at least one noise channel")
        idx = np.asarray(index)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
            raise MotionError(param="index", value=f"{idx.dtype} {idx.shape}",
                              allowed="a 1-D int array")
        if idx.size and (idx.min() < 0 or idx.max() >= len(bank)):
            bad = idx.min() if idx.min() < 0 else idx.max()
            raise MotionError(param="index", value=int(bad), allowed=f"in [0, {len(bank) - 1}]")
        n = idx.size
        self.bank = bank
        self.index = idx.astype(np.intp)
        self.offset = _leaf_array("offset", offset, n)
        self._set_gust_lattice(gust, gust_node, gust_frac, n)
        self.gust_weight = check_real("gust_weight", gust_weight, lo=0.0, hi=1.0,
                                      error=MotionError)
        self.delay = _leaf_array("delay", 0.0 if delay is None else delay, n)
        self.common = common
        self.common_weight = check_real("common_weight", common_weight, lo=0.0, hi=1.0,
                                        error=MotionError)
        if (gust is None and self.gust_weight > 0) or (common is None and self.common_weight > 0):
            raise MotionError("a gust or common weight > 0 needs its channel")
        # Leaves grouped by bank channel, once: evaluation then needs one vectorised call
        # per channel, never one per leaf.
        order = np.argsort(self.index, kind="stable")
        bounds = np.searchsorted(self.index[order], np.arange(len(bank) + 1))
        self._groups = [order[bounds[k]:bounds[k + 1]] for k in range(len(bank))]
        self._contiguous = bool(np.all(np.diff(self.index) >= 0))
        self._slopes: dict[int, NDArray] = {}

    def _set_gust_lattice(self, gust: Any, node: ArrayLike | None, frac: ArrayLike | None,
                          n: int) -> None:
        lattice = () if gust is None else (
            tuple(gust) if isinstance(gust, list | tuple) else (gust,))
        if gust is not None and not lattice:
            raise MotionError("gust must hold at least one noise channel")
        k = max(1, len(lattice))
        nd = np.zeros(n, dtype=np.intp) if node is None else np.asarray(node)
        if nd.shape != (n,) or not np.issubdtype(nd.dtype, np.integer):
            raise MotionError(param="gust_node", value=f"{nd.dtype} {nd.shape}",
                              allowed=f"a 1-D int array of shape ({n},)")
        if nd.size and (nd.min() < 0 or nd.max() >= k):
            bad = nd.min() if nd.min() < 0 else nd.max()
            raise MotionError(param="gust_node", value=int(bad), allowed=f"in [0, {k - 1}]")
        fr = _leaf_array("gust_frac", 0.0 if frac is None else frac, n, lo=0.0)
        if fr.size and fr.max() >= 1.0:
            raise MotionError(param="gust_frac", value=float(fr.max()), allowed="< 1")
        #: The gust lattice's channels (K), the node below each leaf and its fraction;
        #: ``gust`` is the same tuple (None without a gust).
        self.gust_lattice: tuple = lattice
        self.gust: tuple | None = lattice or None
        self.gust_node = nd.astype(np.intp, copy=False)
        self.gust_frac = fr
        self._gust_groups: list | None = None

    def _gust_group_list(self) -> list:
        # Per lattice channel: the leaves reading it as their lower node (weight 1 − f)
        # and as their upper node (weight f > 0); built on first use (the compiled path
        # never needs them).
        if self._gust_groups is None:
            k = len(self.gust_lattice)
            upper = (self.gust_node + 1) % k
            self._gust_groups = [(np.flatnonzero(self.gust_node == j),
                                  np.flatnonzero((upper == j) & (self.gust_frac > 0.0)))
                                 for j in range(k)]
        return self._gust_groups

    def take(self, indices: ArrayLike) -> ChannelDrive:
        """The same drive for the leaves ``indices`` only (their own reads, delays and
        places in the gust field kept)."""
        i = np.asarray(indices, dtype=np.intp)
        return ChannelDrive(self.bank, self.index[i], self.offset[i],
                            gust=self.gust_lattice or None, gust_weight=self.gust_weight,
                            delay=self.delay[i], common=self.common,
                            common_weight=self.common_weight, gust_node=self.gust_node[i],
                            gust_frac=self.gust_frac[i])

    def gust_values(self, times: ArrayLike) -> NDArray[np.float64]:
        """The gust field at each leaf, unweighted: ``(L, T)``, |values| ≤ 1 (zeros
        without a gust)."""
        t = np.asarray(times, dtype=np.float64)
        out = np.zeros((len(self), t.size))
        if not self.gust_lattice:
            return out
        if len(self.gust_lattice) == 1:  # one channel: exactly the old travelling gust
            return self._eval(self.gust_lattice[0], t[None, :] - self.delay[:, None])
        w0 = 1.0 - self.gust_frac
        for j, (lower, upper) in enumerate(self._gust_group_list()):
            ch = self.gust_lattice[j]
            if lower.size:
                out[lower] += w0[lower, None] * self._eval(
                    ch, t[None, :] - self.delay[lower, None])
            if upper.size:
                out[upper] += self.gust_frac[upper, None] * self._eval(
                    ch, t[None, :] - self.delay[upper, None])
        return out

    def _eval(self, channel: Any, t: NDArray, out: NDArray | None = None) -> NDArray:
        from leafwind.noise import loop_interp, loop_slopes

        slopes = self._slopes.get(id(channel))
        if slopes is None:
            slopes = self._slopes[id(channel)] = loop_slopes(channel.table)
        u = (t + channel.phase) * channel.samples_per_second
        return loop_interp(channel.table, u, slopes=slopes, out=out)

    @classmethod
    def single(cls, channel: Any) -> ChannelDrive:
        """One leaf reading one channel exactly: ``N(t) = channel(t)``."""
        return cls((channel,), np.zeros(1, dtype=np.intp), np.zeros(1))

    def __len__(self) -> int:
        return int(self.index.size)

    def __call__(self, times: ArrayLike) -> NDArray[np.float64]:
        """Noise of every leaf at ``times``.

        Parameters
        ----------
        times : array_like of shape (T,)
            Seconds.

        Returns
        -------
        ndarray of shape (L, T), |values| ≤ 1
        """
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1:
            raise MotionError(param="times", value=f"shape {t.shape}", allowed="1-D")
        out = np.empty((len(self), t.size))
        for k, channel in enumerate(self.bank):
            g = self._groups[k]
            if g.size == 0:
                continue
            tt = t[None, :] + self.offset[g, None]
            if self._contiguous:
                self._eval(channel, tt, out=out[int(g[0]):int(g[-1]) + 1])
            else:
                out[g] = self._eval(channel, tt)
        s = self.common_weight
        if s > 0.0:
            out *= 1.0 - s
            out += s * self._eval(self.common, t)
        g = self.gust_weight
        if g > 0.0:
            out *= 1.0 - g
            out += g * self.gust_values(t)
        return out


def mat_leaf_local(angles: ArrayLike, displacement: ArrayLike, *,
                   out: NDArray | None = None) -> NDArray[np.float64]:
    """Local transforms ``T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR)``.

    Written out entry by entry (no matrix products), so it is cheap for 10^6 leaves.

    Parameters
    ----------
    angles : array_like of shape (..., 3)
        (θX, θY, θR), radians.
    displacement : array_like of shape (..., 2)
        (SX, SY), metres.
    out : ndarray of shape (..., 4, 4), optional

    Returns
    -------
    ndarray of shape (..., 4, 4)
    """
    ang = np.asarray(angles)
    disp = np.asarray(displacement)
    if ang.shape[-1:] != (3,) or disp.shape[-1:] != (2,) or ang.shape[:-1] != disp.shape[:-1]:
        raise MotionError(
            f"angles must be (..., 3) and displacement (..., 2) with the same leading shape, "
            f"got {ang.shape} and {disp.shape}"
        )
    dtype = np.result_type(ang.dtype, disp.dtype, np.float32)
    if out is None:
        out = np.empty((*ang.shape[:-1], 4, 4), dtype=dtype)
    elif out.shape != (*ang.shape[:-1], 4, 4):
        raise MotionError(param="out", value=f"shape {out.shape}",
                          allowed=f"of shape {(*ang.shape[:-1], 4, 4)}")
    cx, sx = np.cos(ang[..., 0]), np.sin(ang[..., 0])
    cy, sy = np.cos(ang[..., 1]), np.sin(ang[..., 1])
    cr, sr = np.cos(ang[..., 2]), np.sin(ang[..., 2])
    sysx = sy * sx
    cysx = cy * sx
    # R_X(θX) · R_Z(θR) = [[cr, -sr, 0], [cx sr, cx cr, -sx], [sx sr, sx cr, cx]]; then R_Y.
    np.multiply(sysx, sr, out=out[..., 0, 0])
    out[..., 0, 0] += cy * cr
    np.multiply(sysx, cr, out=out[..., 0, 1])
    out[..., 0, 1] -= cy * sr
    np.multiply(sy, cx, out=out[..., 0, 2])
    np.multiply(cx, sr, out=out[..., 1, 0])
    np.multiply(cx, cr, out=out[..., 1, 1])
    np.negative(sx, out=out[..., 1, 2])
    np.multiply(cysx, sr, out=out[..., 2, 0])
    out[..., 2, 0] -= sy * cr
    np.multiply(cysx, cr, out=out[..., 2, 1])
    out[..., 2, 1] += sy * sr
    np.multiply(cy, cx, out=out[..., 2, 2])
    out[..., 0, 3] = disp[..., 0]
    out[..., 1, 3] = disp[..., 1]
    out[..., 2, 3] = 0.0
    out[..., 3, :3] = 0.0
    out[..., 3, 3] = 1.0
    return out


@dataclass(frozen=True)
class LeafMotion:
    """What equations (9)-(13) give for ``L`` leaves at ``T`` times.

    Attributes
    ----------
    times : ndarray of shape (T,)
    noise : ndarray of shape (L, 3, T)
        (NX, NY, NR), each bounded by 1.
    angles : ndarray of shape (L, T, 3)
        (θX, θY, θR), eqs. (9), (10), (13).
    displacement : ndarray of shape (L, T, 2)
        (SX, SY), eqs. (11), (12).
    local : ndarray of shape (L, T, 4, 4)
        ``T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR)``.
    """

    times: NDArray[np.float64]
    noise: NDArray[np.float64]
    angles: NDArray[np.float64]
    displacement: NDArray[np.float64]
    local: NDArray[np.float64]


class LeafSet:
    """Motion parameters of ``L`` leaves, as arrays, and the noise drives of the 3 axes.

    Parameters
    ----------
    wx, wy, wr, dx, dy, a : float or array_like of shape (L,)
        The amplitudes of eqs. (9)-(13) per leaf (see :class:`LeafMotionParams`).
    drives : tuple of 3 ChannelDrive
        Noise of the X, Y and R axes, each for ``L`` leaves.
    """

    def __init__(self, *, wx: ArrayLike, wy: ArrayLike, wr: ArrayLike, dx: ArrayLike,
                 dy: ArrayLike, a: ArrayLike, drives: tuple[ChannelDrive, ...]) -> None:
        if len(drives) != 3 or not all(isinstance(d, ChannelDrive) for d in drives):
            raise MotionError("drives must be three ChannelDrive objects (X, Y, R)")
        n = len(drives[0])
        if any(len(d) != n for d in drives):
            sizes = [len(d) for d in drives]
            raise MotionError(f"drives must all cover the same leaves, got {sizes}")
        self.n = n
        self.wx = _leaf_array("wx", wx, n, lo=0.0, hi=math.pi)
        self.wy = _leaf_array("wy", wy, n, lo=0.0, hi=math.pi)
        self.wr = _leaf_array("wr", wr, n, lo=0.0, hi=math.pi)
        self.dx = _leaf_array("dx", dx, n, lo=0.0)
        self.dy = _leaf_array("dy", dy, n, lo=0.0)
        self.a = _leaf_array("a", a, n, lo=-10.0, hi=10.0)
        self.drives = tuple(drives)

    @classmethod
    def from_params(cls, params: LeafMotionParams) -> LeafSet:
        """One leaf with ``params``: its noise is exactly the three channels'."""
        drives = tuple(ChannelDrive.single(getattr(params, ax).channel()) for ax in AXES)
        return cls(wx=params.wx, wy=params.wy, wr=params.wr, dx=params.dx, dy=params.dy,
                   a=params.a, drives=drives)

    def __len__(self) -> int:
        return self.n

    def noise(self, times: ArrayLike) -> NDArray[np.float64]:
        """(NX, NY, NR) at ``times`` (T,) → ``(L, 3, T)``."""
        t = np.asarray(times, dtype=np.float64)
        out = np.empty((self.n, 3, t.size))
        for k, drive in enumerate(self.drives):
            out[:, k] = drive(t)
        return out

    def evaluate(self, times: ArrayLike) -> LeafMotion:
        """Equations (9)-(13) and the local transforms at ``times``.

        Parameters
        ----------
        times : array_like of shape (T,)
            Seconds.

        Returns
        -------
        LeafMotion
        """
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise MotionError(param="times", value=f"shape {t.shape}",
                              allowed="a finite 1-D array")
        noise = self.noise(t)
        nx, ny, nr = noise[:, 0], noise[:, 1], noise[:, 2]
        angles = np.empty((self.n, t.size, 3))
        angles[..., 0] = self.wx[:, None] * nx                        # (9)
        angles[..., 1] = self.wy[:, None] * ny                        # (10)
        angles[..., 2] = self.wr[:, None] * nr + self.a[:, None] * angles[..., 0]  # (13)
        disp = np.empty((self.n, t.size, 2))
        disp[..., 0] = self.dx[:, None] * nx                          # (11)
        disp[..., 1] = self.dy[:, None] * ny                          # (12)
        local = mat_leaf_local(angles, disp)
        return LeafMotion(times=t, noise=noise, angles=angles, displacement=disp, local=local)


def leaf_local_transforms(leaves: LeafSet | LeafMotionParams, times: ArrayLike) -> NDArray:
    """Local transforms of every leaf at ``times``: ``(L, T, 4, 4)``.

    A shortcut for ``leaves.evaluate(times).local``; use :meth:`LeafSet.evaluate` to get
    the noise, angles and displacements too.
    """
    if isinstance(leaves, LeafMotionParams):
        leaves = LeafSet.from_params(leaves)
    return leaves.evaluate(times).local
