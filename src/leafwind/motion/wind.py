"""Wind: direction, speed, gustiness, turbulence and sync, mapped onto the noise channels.

The leaf parameters of :class:`~leafwind.motion.LeafMotionParams` are read as those of a
*gentle breeze* (Beaufort 3, 4.5 m/s, turbulence 0.25), the paper's setting; a wind scales
them:

- amplitudes (W, D) by ``f(v) = tanh(v / 6) / tanh(4.5 / 6)`` (1 for the gentle breeze,
  saturating at about 1.6 in a gale), with W capped at π/2;
- periods by ``clip(sqrt(4.5 / v), 0.5, 3)`` (faster flutter in stronger wind);
- β by ``−0.8 · (turbulence − 0.25)`` (more turbulent, rougher motion: finding 1),
  kept inside (1.1, 2.9);
- the mean downwind lean of each leaf (in its attachment, so eqs. (9)-(13) and their bounds
  hold unchanged for the local motion): its tip turns towards the wind by
  ``0.7 · (1 − exp(−v / 10))`` rad (at most the angle between them);
- branch sway amplitude ``min(0.35, 0.004 · f(v) · o(v, d) · length / d)`` radians for a
  branch of base diameter d: it grows with length and falls with thickness, and a thick
  part needs a stronger wind to move, as the Beaufort scale describes (force 3 leaves and
  twigs in constant motion, 4 small branches begin to move, 7 whole trees in motion). The
  onset factor ``o = min(1, (v / v_on(d))²)`` (drag grows like v²) reaches 1 at
  ``v_on(d) = 4.5 · (d / 4 mm)^0.325`` m/s: a 4-mm twig at force 3, a 25-mm branch at
  force 4-5 (8.2 m/s), an 18-cm trunk at force 7 (15.5 m/s); twigs up to 4 mm are
  unchanged at and above the gentle breeze. Measured per preset in docs/reproduction.md.

Gusts are a field over the ground carried along with the mean wind (Taylor's frozen
turbulence): a slow 1/f^β channel per node of a lattice across the wind, nodes
:attr:`Wind.gust_spacing` apart, each point reading the two nodes beside it blended
linearly (:meth:`Wind.gust_lattice`), delayed by ``(p · direction) / speed``. Along the
wind a point downstream sees the same gust later; across it the correlation falls over
the integral length :attr:`Wind.correlation_length` (``gust_length``; by default
``0.3 · speed · T_u``, the lateral/longitudinal scale ratio of ESDU 85020 times the
gust's longitudinal length, see docs/method.md). ``gust_length = inf`` is one channel for
the whole scene (every point in phase across the wind). ``gustiness`` is the gust's
mixing weight; ``sync`` mixes in a common, undelayed channel (1: all leaves in phase).
The field is sampled at each leaf's petiole base and each branch's base.

Presets, a Beaufort-like ladder (speed at 10 m, m/s):

==================  ========  =====  =========  ==========  ============
preset              Beaufort  speed  gustiness  turbulence  gust length
==================  ========  =====  =========  ==========  ============
calm                0         0.2    0.05       0.10        0.65 m
light-air           1         1.0    0.10       0.15        2.3 m
light-breeze        2         2.5    0.15       0.20        3.6 m
gentle-breeze       3         4.5    0.20       0.25        4.9 m
moderate-breeze     4         7.0    0.25       0.30        7.6 m
fresh-breeze        5         9.5    0.30       0.35        10.3 m
strong-breeze       6         12.5   0.35       0.45        13.6 m
near-gale           7         15.5   0.40       0.50        16.8 m
gale                8         19.0   0.45       0.60        20.6 m
==================  ========  =====  =========  ==========  ============

(the gust length follows from the speed, :attr:`Wind.correlation_length`).

``breeze`` is an alias of ``gentle-breeze``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._rng import RngLike
from leafwind._validate import check_choice, check_int, check_real
from leafwind.errors import MotionError
from leafwind.motion.hierarchy import BranchSet, Rig
from leafwind.motion.layouts import Layout
from leafwind.motion.leaf import AXES, ChannelDrive, ChannelSpec, LeafMotionParams, LeafSet
from leafwind.motion.transforms import mat_from_axis_angle, mat_inverse_rigid

__all__ = ["PRESETS", "REFERENCE_SPEED", "Wind", "bank_seed", "build_rig",
           "gust_correlation", "loop_period"]

REFERENCE_SPEED = 4.5
REFERENCE_TURBULENCE = 0.25

#: name → (Beaufort number, speed m/s, gustiness, turbulence)
PRESETS: dict[str, tuple[int, float, float, float]] = {
    "calm": (0, 0.2, 0.05, 0.10),
    "light-air": (1, 1.0, 0.10, 0.15),
    "light-breeze": (2, 2.5, 0.15, 0.20),
    "gentle-breeze": (3, 4.5, 0.20, 0.25),
    "moderate-breeze": (4, 7.0, 0.25, 0.30),
    "fresh-breeze": (5, 9.5, 0.30, 0.35),
    "strong-breeze": (6, 12.5, 0.35, 0.45),
    "near-gale": (7, 15.5, 0.40, 0.50),
    "gale": (8, 19.0, 0.45, 0.60),
}
ALIASES = {"breeze": "gentle-breeze"}

#: Ratio of the lateral to the longitudinal integral scale of the along-wind gust: 0.3
#: near the ground (ESDU 85020; von Kármán's isotropic turbulence gives 0.5).
LATERAL_SCALE_RATIO = 0.3
#: Integral time scale of the gust channel (β 2.6, looped) over its period: its
#: autocorrelation integrated to the first zero, 3.6 s of 32 s (docs/method.md).
GUST_TIME_FRACTION = 0.113
#: Shortest default correlation length, metres (a calm still has gusts a leaf wide).
MIN_GUST_LENGTH = 0.5
#: Distinct lattice nodes across the wind: past them the lattice repeats (at the
#: default spacing, a few hundred metres to kilometres).
GUST_NODES = 256


def _lattice_weights(frac: NDArray) -> tuple[NDArray, NDArray]:
    return 1.0 - frac, frac


def gust_correlation(distance: ArrayLike, length: float, *,
                     samples: int = 2048) -> NDArray[np.float64]:
    """Across-wind correlation of the gust field at ``distance`` (m) for correlation
    length ``length`` (m): the exact correlation of two points' lattice blends,
    averaged over where the pair sits between the nodes.

    Two points at lattice coordinates ``u₁, u₂`` (across / spacing) read nodes with
    weights ``w(u)`` (``1 − f`` on the node below, ``f`` above), so, the nodes being
    independent with equal variance, their correlation is ``Σ_k w_k(u₁) w_k(u₂) /
    (|w(u₁)| |w(u₂)|)``; averaged over the pair's phase ``f₁`` it is a function ``R(r)`` of
    ``r = distance / spacing`` alone: 1 at 0, ``π/4 − 1/2`` at one spacing, 0 past two,
    with integral ``∫R dr = GUST_INTEGRAL · spacing = length``.

    Returns
    -------
    ndarray, the shape of ``distance``

    References
    ----------
    G. I. Taylor, "The spectrum of turbulence", Proc. R. Soc. A 164 (1938) (the frozen
    field carried by the mean wind); ESDU 85020 (1985) for the lateral integral scale.
    """
    r = np.abs(np.asarray(distance, dtype=np.float64))
    if math.isinf(length):
        return np.ones(r.shape)
    u1 = (np.arange(samples) + 0.5) / samples
    u2 = u1[None, :] + (r / (length / GUST_INTEGRAL)).reshape(-1, 1)
    j2 = np.floor(u2)
    f2 = u2 - j2
    a0, a1 = _lattice_weights(u1)
    b0, b1 = _lattice_weights(f2)
    # Node 0 and 1 carry point 1; point 2 is on nodes j2 and j2 + 1.
    dot = np.where(j2 == 0, a0 * b0 + a1 * b1, 0.0) + np.where(j2 == 1, a1 * b0, 0.0)
    rho = dot / (np.hypot(a0, a1) * np.hypot(b0, b1))
    return rho.mean(axis=1).reshape(r.shape)


#: ``∫₀^∞ R(r) dr`` in lattice spacings (:func:`gust_correlation`), so that the spacing
#: is ``correlation_length / GUST_INTEGRAL``.
GUST_INTEGRAL = 0.7768


@dataclass(frozen=True)
class Wind:
    """A wind over the scene.

    Attributes
    ----------
    direction : tuple of 3 floats
        Where the wind blows to (normalised; its vertical part is ignored).
    speed : float
        Mean speed, m/s, ≥ 0.
    gustiness : float
        Weight of the travelling gust in each leaf's noise, 0-1.
    turbulence : float
        0-1; lowers β (rougher motion).
    sync : float
        0 (leaves independent) to 1 (in phase).
    seed : int
        Seed of the gust and common channels.
    gust_length : float or None
        Across-wind correlation length of the gust field (its integral scale), metres,
        > 0; ``inf``: one gust channel for the whole scene. None (default): from the
        speed, :attr:`correlation_length`.
    """

    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    speed: float = REFERENCE_SPEED
    gustiness: float = 0.2
    turbulence: float = REFERENCE_TURBULENCE
    sync: float = 0.0
    seed: int = 0
    gust_length: float | None = None

    def __post_init__(self) -> None:
        d = np.asarray(self.direction, dtype=np.float64)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise MotionError(param="direction", value=self.direction,
                              allowed="3 finite numbers")
        if math.hypot(d[0], d[2]) < 1e-9:
            raise MotionError(param="direction", value=self.direction,
                              allowed="a vector with a horizontal part (x or z)")
        check_real("speed", self.speed, lo=0.0, hi=100.0, error=MotionError)
        for name in ("gustiness", "turbulence", "sync"):
            check_real(name, getattr(self, name), lo=0.0, hi=1.0, error=MotionError)
        check_int("seed", self.seed, lo=0, error=MotionError)
        if self.gust_length is not None:
            ok = isinstance(self.gust_length, int | float | np.floating) and \
                not isinstance(self.gust_length, bool) and self.gust_length > 0 and \
                not math.isnan(self.gust_length)
            if not ok or (not math.isinf(self.gust_length) and self.gust_length > 1e6):
                raise MotionError(param="gust_length", value=self.gust_length,
                                  allowed="a length in (0, 1e6] metres, inf, or unset")

    @classmethod
    def preset(cls, name: str, **changes: object) -> Wind:
        """The named preset (see the module's table), with ``changes`` applied."""
        key = ALIASES.get(name, name)
        check_choice("preset", key, (*PRESETS, *ALIASES), error=MotionError)
        _, speed, gust, turb = PRESETS[key]
        return replace(cls(speed=speed, gustiness=gust, turbulence=turb), **changes)

    @property
    def unit_direction(self) -> NDArray[np.float64]:
        """Horizontal unit vector the wind blows towards, shape (3,)."""
        d = np.array([self.direction[0], 0.0, self.direction[2]], dtype=np.float64)
        return d / np.linalg.norm(d)

    @property
    def strength(self) -> float:
        """``f(v)``: the amplitude factor, 1 for the gentle breeze."""
        return math.tanh(self.speed / 6.0) / math.tanh(REFERENCE_SPEED / 6.0)

    @property
    def period_factor(self) -> float:
        return float(np.clip(math.sqrt(REFERENCE_SPEED / max(self.speed, 1e-6)), 0.5, 3.0))

    @property
    def lean_angle(self) -> float:
        """Mean downwind turn of a leaf's tip, radians."""
        return 0.7 * (1.0 - math.exp(-self.speed / 10.0))

    def channel(self, spec: ChannelSpec) -> ChannelSpec:
        """``spec`` as this wind changes it (β and period)."""
        beta = float(np.clip(spec.beta - 0.8 * (self.turbulence - REFERENCE_TURBULENCE),
                             1.1, 2.9))
        if abs(self.turbulence - REFERENCE_TURBULENCE) < 1e-12:
            beta = spec.beta
        return replace(spec, beta=beta, period=spec.period * self.period_factor)

    def leaf(self, params: LeafMotionParams) -> LeafMotionParams:
        """``params`` (read as a gentle breeze's) in this wind."""
        f = self.strength
        w = {k: min(getattr(params, k) * f, math.pi / 2) for k in ("wx", "wy", "wr")}
        return replace(params, dx=params.dx * f, dy=params.dy * f,
                       **w, **{ax: self.channel(getattr(params, ax)) for ax in AXES})

    def delays(self, positions: NDArray) -> NDArray[np.float64]:
        """Gust arrival delay of points ``(N, 3)``: position along the wind / speed, (N,)."""
        along = np.asarray(positions, dtype=np.float64) @ self.unit_direction
        if self.speed <= 0.0:
            return np.zeros(along.shape)
        return along / self.speed

    def gust_spec(self, axis: int, node: int = 0) -> ChannelSpec:
        """The slow gust channel of an axis (0, 1, 2 = X, Y, R; 10, 11 the branch sway)
        at lattice node ``node`` (node 0, through the origin, is the single gust channel
        of ``gust_length = inf``)."""
        r = int(node) % GUST_NODES
        seed = _seed_int(self.seed, 1, axis) if r == 0 else _seed_int(self.seed, 1, axis, 1, r)
        return ChannelSpec(beta=2.6, period=max(32.0, 4 * 8.0 * self.period_factor),
                           seed=seed, rate=8.0)

    @property
    def correlation_length(self) -> float:
        """``L``, the across-wind integral scale of the gust, metres: ``gust_length``, or
        ``max(0.5, 0.3 · speed · T_u)`` with ``T_u = 0.113 · gust period`` the gust's
        integral time scale (3.6 s at and above the gentle breeze), so that its
        longitudinal scale is ``speed · T_u`` (Taylor) and the lateral one 0.3 of it."""
        if self.gust_length is not None:
            return float(self.gust_length)
        t_u = GUST_TIME_FRACTION * self.gust_spec(0).period
        return max(MIN_GUST_LENGTH, LATERAL_SCALE_RATIO * self.speed * t_u)

    @property
    def gust_spacing(self) -> float:
        """Spacing of the gust lattice across the wind, metres (inf: one channel)."""
        return self.correlation_length / GUST_INTEGRAL

    def across(self, positions: ArrayLike) -> NDArray[np.float64]:
        """Coordinate of points ``(N, 3)`` across the wind (along ``up × direction``), m."""
        p = np.asarray(positions, dtype=np.float64)
        d = self.unit_direction
        return p[..., 0] * d[2] - p[..., 2] * d[0]

    def gust_lattice(self, axis: int, positions: ArrayLike, *, method: str = "mpd",
                     loop: float | None = None,
                     places: tuple | None = None) -> tuple[tuple, NDArray, NDArray]:
        """The gust lattice that points ``(N, 3)`` read on ``axis``.

        Returns ``(channels, node, frac)``: the ``K`` node channels spanning the points
        (node ``k`` is lattice node ``j_min + k``), the node below each point ``(N,)``
        and its fraction of the way to the next ``(N,)``, as
        :class:`~leafwind.motion.ChannelDrive` takes them. A point reads
        ``(1 − frac)·G_node + frac·G_(node+1)``. ``places``: the points' places computed
        once for several axes (the arrays are then shared).
        """
        j0, k, node, frac = self._gust_places(positions) if places is None else places
        base = replace(self.gust_spec(axis), method=method)
        chans = tuple(_looped(replace(base, seed=self.gust_spec(axis, j0 + i).seed), loop)
                      .channel() for i in range(k))
        return chans, node, frac

    def _gust_places(self, positions: ArrayLike) -> tuple[int, int, NDArray, NDArray]:
        """``(j_min, K, node, frac)`` of points ``(N, 3)`` in the lattice (the same on
        every axis): the lowest lattice node used, the nodes spanned, each point's node
        (relative to ``j_min``, modulo :data:`GUST_NODES`) and fraction."""
        spacing = self.gust_spacing
        a = self.across(positions)
        u = np.zeros(a.shape) if math.isinf(spacing) else a / spacing
        j = np.floor(u)
        frac = u - j
        j0 = int(j.min()) if j.size else 0
        top = int((j + (frac > 0)).max()) if j.size else 0
        k = min(top - j0 + 1, GUST_NODES)
        j -= j0
        node = np.mod(j, k, out=j).astype(np.intp)
        return j0, k, node, frac

    def field(self, points: ArrayLike, times: ArrayLike, *, method: str | tuple = "mpd",
              loop: float | None = None) -> NDArray[np.float64]:
        """The gust field's input to the X, Y and R leaf drives at ground points.

        Parameters
        ----------
        points : array_like of shape (P, 2)
            (x, z) on the ground, metres.
        times : array_like of shape (T,)
            Seconds.
        method : str or tuple of 3 str
            Noise method of the gust channels (a scene's: its X, Y, R channels').
        loop : float, optional
            The loop duration a scene's channels are fitted to (``duration`` with
            ``loop = true``).

        Returns
        -------
        ndarray of shape (P, T, 3)
            ``gustiness · gust(p, t)`` per axis: what the field adds to each leaf's N
            there (``N = (1 − g)·[...] + this``); zeros without a gust.

        See :meth:`leafwind.scene.Scene.wind_field` for a scene's own field.

        References
        ----------
        Taylor's frozen turbulence (Taylor 1938): ``G(p, t) = F(p · e, t − p · d / U)``
        with ``d`` the direction, ``e = up × d``; docs/method.md, "The gust field".
        """
        from leafwind.motion.leaf import ChannelDrive

        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise MotionError(param="points", value=f"shape {pts.shape}",
                              allowed="finite (P, 2) x, z")
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise MotionError(param="times", value=f"shape {t.shape}",
                              allowed="a finite 1-D array")
        methods = (method,) * 3 if isinstance(method, str) else tuple(method)
        if len(methods) != 3:
            raise MotionError(param="method", value=method, allowed="a method or 3 of them")
        out = np.zeros((pts.shape[0], t.size, 3))
        if self.gustiness <= 0 or self.speed <= 0 or pts.shape[0] == 0:
            return out
        p3 = np.stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]], -1)
        delay = self.delays(p3)
        for axis in range(3):
            chans, node, frac = self.gust_lattice(axis, p3, method=methods[axis], loop=loop)
            drive = ChannelDrive(chans[:1], np.zeros(len(pts), dtype=np.intp),
                                 np.zeros(len(pts)), gust=chans, gust_weight=self.gustiness,
                                 delay=delay, gust_node=node, gust_frac=frac)
            out[:, :, axis] = self.gustiness * drive.gust_values(t)
        return out


#: (diameter m, speed m/s) at which a part's sway reaches its full amplitude: a twig at
#: Beaufort 3 (the reference breeze), a trunk of 18 cm at Beaufort 7.
_ONSET_TWIG = (0.004, REFERENCE_SPEED)
_ONSET_TRUNK = (0.18, 15.5)
_ONSET_EXPONENT = math.log(_ONSET_TRUNK[1] / _ONSET_TWIG[1]) / math.log(
    _ONSET_TRUNK[0] / _ONSET_TWIG[0])


def onset_speed(thickness: ArrayLike) -> NDArray[np.float64]:
    """Wind speed (m/s) at which a branch of base diameter ``thickness`` (m) sways fully."""
    d = np.asarray(thickness, dtype=np.float64)
    return _ONSET_TWIG[1] * (d / _ONSET_TWIG[0]) ** _ONSET_EXPONENT


def onset_factor(speed: float, thickness: ArrayLike) -> NDArray[np.float64]:
    """``min(1, (speed / onset_speed)²)``: how much of its sway a branch shows (drag ∝ v²)."""
    return np.minimum(1.0, (speed / onset_speed(thickness)) ** 2)


def _seed_int(*key: int) -> int:
    return int(np.random.SeedSequence(list(key)).generate_state(1)[0])


def bank_seed(scene_seed: int, channel_seed: int, axis: int, j: int) -> int:
    """Seed of bank channel ``j`` of a leaf axis (0, 1, 2 = X, Y, R) in a multi-leaf rig.

    Derived by :class:`numpy.random.SeedSequence` from the scene seed *and* the channel's
    own seed, so ``motion.x.seed`` changes the X noise of every leaf (and nothing else),
    and the same seeds give the same bytes.
    """
    return _seed_int(scene_seed, channel_seed, axis, j)


def loop_period(period: float, duration: float) -> float:
    """``period`` moved to the nearest ``duration / m`` (``m`` ≥ 1 a whole number of cycles).

    A channel with that period repeats after ``duration``: ``N(t + duration) = N(t)``.
    """
    m = max(1, math.floor(duration / period + 0.5))
    return duration / m


def _looped(spec: ChannelSpec, loop: float | None) -> ChannelSpec:
    if loop is None:
        return spec
    if spec.anchored:  # an anchored channel repeats after its path and mirror, 2·period
        return replace(spec, period=loop_period(2.0 * spec.period, loop) / 2.0)
    return replace(spec, period=loop_period(spec.period, loop))


def _drive(spec: ChannelSpec, n: int, *, seeds: list[int], offset_seed: list[int],
           wind: Wind, axis: int, delays: NDArray, single: bool,
           loop: float | None, positions: NDArray, places: tuple | None,
           rows: NDArray | None = None) -> ChannelDrive:
    spec = _looped(spec, loop)
    if single:
        bank = (spec.channel(),)
        index = np.zeros(n, dtype=np.intp)
        offset = np.zeros(n)
    else:
        k = len(seeds)
        bank = tuple(replace(spec, seed=s).channel() for s in seeds)
        g = np.random.default_rng(np.random.SeedSequence(offset_seed))
        if spec.anchored:
            # Every leaf reads its path from the same start (no time offsets, the paper's
            # reading), so leaves on one channel move as one: interleave the channels, so
            # that those are never neighbours.
            index = (np.arange(n) % k).astype(np.intp)
            offset = np.zeros(n)
        else:
            # Contiguous blocks: one vectorised call per bank channel; the random offsets
            # (spread over a period) make the leaves of one block independent-looking.
            index = (np.arange(n) * k // n).astype(np.intp)
            offset = spec.period * g.random(n)
    if rows is not None:  # each takes the channel and offset of its ``rows`` entry
        index, offset = index[rows], offset[rows]
    gust = common = node = frac = None
    if wind.gustiness > 0 and wind.speed > 0:
        gust, node, frac = wind.gust_lattice(axis, positions, method=spec.method, loop=loop,
                                             places=places)
    if wind.sync > 0:
        common = bank[0]
    return ChannelDrive(bank, index, offset, gust=gust, gust_weight=wind.gustiness if gust else 0.0,
                        delay=delays, common=common, common_weight=wind.sync,
                        gust_node=node, gust_frac=frac)


#: Realisations per anchored axis in a multi-leaf rig: its leaves have no time offsets to
#: tell them apart, so they need more channels than a looping bank.
ANCHORED_BANK = 64


def _bank_count(spec: ChannelSpec, bank_size: int, n: int) -> int:
    return max(1, min(ANCHORED_BANK if spec.anchored else bank_size, n))


def build_rig(layout: Layout, leaf: LeafMotionParams | None = None, wind: Wind | None = None,
              *, rng: RngLike = 0, variation: float = 0.2, bank_size: int = 8,
              branch_channel: ChannelSpec | None = None, loop: float | None = None) -> Rig:
    """Turn a layout at rest into a :class:`Rig` moving in ``wind``.

    Parameters
    ----------
    layout : Layout
    leaf : LeafMotionParams, optional
        The species' motion parameters in a gentle breeze (default: *Cornus walteri*).
    wind : Wind, optional
        Default: the gentle breeze.
    rng : int
        Seed of every per-leaf draw (amplitude spread, noise offsets, bank channels),
        drawn in leaf order, never from positions. A leaf axis's bank channels take their
        seeds from this seed and the axis channel's own seed (:func:`bank_seed`).
    variation : float
        Relative spread of the per-leaf amplitudes, 0-1.
    bank_size : int
        Noise channels per axis shared by the leaves (each at its own offset).
    branch_channel : ChannelSpec, optional
        Base channel of the branch sway (default β 2.6, period 12 s: slower and smoother
        than the leaves).
    loop : float, optional
        A duration (s) the motion must repeat over: every channel's period (the leaves',
        the gust's, the branch sway's and so the sync's, after the wind has scaled them)
        becomes :func:`loop_period` of it, so poses at ``t`` and ``t + loop`` are equal.
        None (default): the periods as given.

    Notes
    -----
    A layout with one leaf uses the leaf's channel specs exactly (their seeds and phases),
    so the single-leaf scene is the paper's setting. With more leaves, each axis has a
    bank of ``bank_size`` channels whose seeds come from ``(rng, channel seed, axis, j)``;
    the leaves' offsets into them and their amplitude spread come from ``rng`` alone. The
    branch sway's bank seeds come from ``rng`` alone.
    """
    if not isinstance(layout, Layout):
        raise MotionError(param="layout", value=type(layout).__name__, allowed="a Layout")
    leaf = LeafMotionParams() if leaf is None else leaf
    wind = Wind() if wind is None else wind
    if not isinstance(rng, int) or isinstance(rng, bool) or rng < 0:
        raise MotionError(param="rng", value=rng, allowed="a non-negative int seed")
    if loop is not None:
        loop = check_real("loop", loop, lo=0.0, hi=86400.0, lo_open=True, error=MotionError)
    var = check_real("variation", variation, lo=0.0, hi=1.0, error=MotionError)
    k = check_int("bank_size", bank_size, lo=1, hi=256, error=MotionError)
    seed = int(rng)
    n = layout.n_leaves
    p = wind.leaf(leaf)

    # Per-leaf amplitude spread, drawn from the seed in leaf order.
    g = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    spread = 1.0 + var * g.uniform(-1.0, 1.0, size=(6, n)) if n > 1 else np.ones((6, n))
    base_pos = layout.leaf_rest[:, :3, 3]
    delays = wind.delays(base_pos)
    # The leaves' places in the gust field, shared by the three axes' drives.
    places = wind._gust_places(base_pos) if wind.gustiness > 0 and wind.speed > 0 else None
    single = n == 1
    drives = tuple(
        _drive(spec, n, seeds=[bank_seed(seed, spec.seed, i, j)
                               for j in range(_bank_count(spec, k, n))],
               offset_seed=[seed, 100 + i], wind=wind, axis=i, delays=delays, single=single,
               loop=loop, positions=base_pos, places=places)
        for i, spec in enumerate(getattr(p, ax) for ax in AXES)
    )
    leaves = LeafSet(
        wx=np.minimum(p.wx * spread[0], math.pi), wy=np.minimum(p.wy * spread[1], math.pi),
        wr=np.minimum(p.wr * spread[2], math.pi), dx=p.dx * spread[3], dy=p.dy * spread[4],
        a=p.a * spread[5], drives=drives,
    )

    # Branches: amplitude from length / thickness and the wind; slow, smooth channels.
    bspec = wind.channel(branch_channel or ChannelSpec(beta=2.6, period=12.0, seed=11))
    # A stem of several segments (Layout.sway_share): the stem's amplitude, split over its
    # segments, and every segment reads the stem's noise (index, offset, gust delay).
    b = layout.parent.size
    s_len, s_thick, share, stem = layout.sway_share()
    amp = share * np.minimum(0.35, 0.004 * wind.strength * onset_factor(wind.speed, s_thick)
                             * s_len / s_thick)
    amplitude = np.stack([amp, 0.6 * amp], -1)
    # Every segment of a stem reads the gust where its stem starts (delay and lattice).
    bpos = layout.branch_rest[stem, :3, 3]
    bdelay = wind.delays(bpos)
    bplaces = (wind._gust_places(bpos) if wind.gustiness > 0 and wind.speed > 0 else None)
    kb = max(1, min(k, b))
    bdrives = tuple(
        _drive(bspec, b, seeds=[_seed_int(seed + 1, 10 + i, j) for j in range(kb)],
               offset_seed=[seed + 1, 110 + i], wind=wind, axis=10 + i, delays=bdelay,
               single=False, loop=loop, positions=bpos, places=bplaces, rows=stem)
        for i in range(2)
    )
    branches = BranchSet(layout.parent, layout.branch_rest, layout.branch_length,
                         layout.branch_thickness, amplitude, bdrives)

    # Downwind lean, in the attachment: the tip turns towards the wind about the petiole
    # base, so the base stays on the twig.
    rest = layout.leaf_rest.copy()
    lean = wind.lean_angle
    if lean > 0:
        z = rest[:, :3, 2]
        w = wind.unit_direction
        axis = np.cross(z, w)
        ang = np.minimum(lean, np.arccos(np.clip(z @ w, -1.0, 1.0)))
        rot = mat_from_axis_angle(axis, ang)
        rest[:, :3, :3] = rot[:, :3, :3] @ rest[:, :3, :3]
    attachment = mat_inverse_rigid(layout.branch_rest[layout.leaf_branch]) @ rest
    return Rig(branches, leaves, layout.leaf_branch, attachment)
