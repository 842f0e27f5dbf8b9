"""Leaf flutter and blade bending: the fast, small motion on top of eqs. (9)-(13).

Flutter is a rotation of the lamina about its base (the petiole's end), applied after the
paper's local motion::

    world(t) = branch(t) · attachment · local(t) · F(t)
    F(t) = T(0, 0, p) · R_X(χ(t)) · R_Z(ψ(t)) · T(0, 0, −p)

with ``p`` the petiole length (× the leaf's scale), χ the pitch of the blade about its
across axis X and ψ its twist about the midrib. ``local`` stays eqs. (9)-(13) exactly;
the pivot at the lamina's base keeps the straight petiole (drawn from ``local``) joined
to the blade. Each angle is its amplitude times the increment of a fast, low-β bounded
noise channel of its own over ``step`` seconds (a band around 1 / (2 step)), read at a
per-leaf time offset::

    χ = P · B_P(t),   ψ = Q · B_Q(t),   B(t) = (N(t) − N(t − step)) / 2

The bend is a deformation of the blade (:func:`bend_lamina`), two numbers per leaf and
frame: the angle the midrib turns from base to tip, which lags the base's pitch by
``lag`` seconds (the tip follows the base late), and the roll of the margins towards the
upper side (reconfiguration: the blade curls into a trough, then a cone, in strong wind)::

    bend = −B · B_P(t − lag),   curl = C · (1 + N_C(t)) / 2

so ``|χ| ≤ P``, ``|ψ| ≤ Q``, ``|bend| ≤ B``, ``0 ≤ curl ≤ C``. How the amplitudes follow
the wind speed, and why: docs/method.md, "Flutter and bend".

References
----------
Tadrist, L., Saudreau, M., Hémon, P., Amandolese, X., Marquier, A., Leclercq, T. &
de Langre, E. (2018). Foliage motion under wind, from leaf flutter to branch buffeting.
J. R. Soc. Interface 15: 20180010. Vogel, S. (1989). Drag and reconfiguration of broad
leaves in high winds. J. Exp. Bot. 40: 941-948.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._validate import check_real
from leafwind.errors import MotionError
from leafwind.motion.leaf import ChannelDrive, ChannelSpec, _leaf_array

__all__ = ["FlutterParams", "FlutterSet", "bend_lamina", "flutter_factor",
           "mat_flutter", "reconfiguration"]

#: Wind speed (m/s) the amplitudes are given at: the gentle breeze of the paper's setting.
REFERENCE_SPEED = 4.5
#: Flutter onset speed (m/s): below it a leaf hardly flutters.
FLUTTER_ONSET = 1.5
#: Exponent of flutter's weak growth with speed past the onset.
FLUTTER_EXPONENT = 0.25
#: Speed (m/s) at which the blade is half reconfigured (curl at half its amplitude).
CURL_SPEED = 10.0
#: Largest flutter angle the wind may scale an amplitude to, rad.
ANGLE_CAP = math.pi / 4


def flutter_factor(speed: float) -> float:
    """How much of its flutter a leaf shows at ``speed`` (m/s), 1 at the gentle breeze.

    ``φ(v) = o(v) · (v / 4.5)^0.25 / o(4.5)`` with the onset ``o(v) = 1 − exp(−(v/1.5)²)``:
    nothing in calm air, most of it from a light breeze on, then a weak growth (1.43× in a
    gale), as leaf flutter is measured to depend weakly on the wind speed.
    """
    v = check_real("speed", speed, lo=0.0, hi=100.0, error=MotionError)

    def onset(u: float) -> float:
        return 1.0 - math.exp(-(u / FLUTTER_ONSET) ** 2)

    return onset(v) * (v / REFERENCE_SPEED) ** FLUTTER_EXPONENT / onset(REFERENCE_SPEED)


def reconfiguration(speed: float) -> float:
    """How far the blade is reconfigured at ``speed`` (m/s), 0-1: ``r = x / (1 + x)``,
    ``x = (v / 10)²`` (drag ∝ v²; half way at 10 m/s, where broad leaves start to roll)."""
    v = check_real("speed", speed, lo=0.0, hi=100.0, error=MotionError)
    x = (v / CURL_SPEED) ** 2
    return x / (1.0 + x)


_PITCH = ChannelSpec(beta=1.2, period=4.0, seed=31, rate=24.0)
_TWIST = ChannelSpec(beta=1.2, period=3.0, seed=32, rate=24.0)
_CURL = ChannelSpec(beta=2.2, period=6.0, seed=33, rate=4.0)


@dataclass(frozen=True)
class FlutterParams:
    """Flutter and bend of a species' leaf, at the gentle breeze (4.5 m/s).

    Attributes
    ----------
    flutter : float
        Strength multiplier of the flutter angles, ≥ 0 (0: no flutter).
    pitch, twist : float
        Amplitudes P of the pitch about the lamina's X and Q of the twist about the
        midrib, radians, at strength 1.
    bend : float
        Strength multiplier of the blade's deformation, ≥ 0 (0: a rigid blade).
    bend_angle : float
        Amplitude B of the midrib's turn from base to tip, radians, at strength 1.
    curl_angle : float
        Amplitude C of the margins' roll, radians, fully reconfigured, at strength 1.
    lag : float
        Seconds the tip's bend lags the base's pitch.
    step : float
        The flutter is a channel's increment over ``step`` seconds, ``(N(t) − N(t −
        step)) / 2``: a band-pass of the 1/f^β noise whose power peaks near
        ``1 / (2 step)`` (5 Hz at 0.1 s) and vanishes at 0 Hz, so the flutter adds to the
        rigid motion's spectrum where leaf flutter is measured, not under it.
    pitch_channel, twist_channel, curl_channel : ChannelSpec
        Their noise: fast, low-β channels for the flutter (content from 1/period to
        about rate/2), a slow one for the curl.
    """

    flutter: float = 1.0
    pitch: float = 0.25
    twist: float = 0.35
    bend: float = 1.0
    bend_angle: float = 0.6
    curl_angle: float = 1.2
    lag: float = 0.06
    step: float = 0.1
    pitch_channel: ChannelSpec = field(default=_PITCH)
    twist_channel: ChannelSpec = field(default=_TWIST)
    curl_channel: ChannelSpec = field(default=_CURL)

    def __post_init__(self) -> None:
        for name in ("flutter", "bend"):
            check_real(name, getattr(self, name), lo=0.0, hi=4.0, error=MotionError)
        for name in ("pitch", "twist", "bend_angle"):
            check_real(name, getattr(self, name), lo=0.0, hi=math.pi / 2, error=MotionError)
        check_real("curl_angle", self.curl_angle, lo=0.0, hi=math.pi, error=MotionError)
        check_real("lag", self.lag, lo=0.0, hi=1.0, error=MotionError)
        check_real("step", self.step, lo=0.0, hi=1.0, lo_open=True, error=MotionError)
        for name in ("pitch_channel", "twist_channel", "curl_channel"):
            if not isinstance(getattr(self, name), ChannelSpec):
                raise MotionError(param=name, value=getattr(self, name),
                                  allowed="a ChannelSpec")

    @property
    def off(self) -> bool:
        """Both parts switched off: the leaves are the paper's rigid ones."""
        return self.flutter == 0.0 and self.bend == 0.0

    def with_(self, **changes: Any) -> FlutterParams:
        """A copy with ``changes`` applied (validated)."""
        return replace(self, **changes)


def mat_flutter(angles: ArrayLike, pivot: ArrayLike, *,
                out: NDArray | None = None) -> NDArray[np.float64]:
    """``F = T(0, 0, p) · R_X(χ) · R_Z(ψ) · T(0, 0, −p)``: the flutter about the lamina base.

    Parameters
    ----------
    angles : array_like of shape (..., 2)
        (χ, ψ): pitch about X and twist about the midrib Z, radians.
    pivot : array_like, broadcastable to angles.shape[:-1]
        ``p``, the lamina base's distance along Z from the petiole base, metres.
    out : ndarray of shape (..., 4, 4), optional

    Returns
    -------
    ndarray of shape (..., 4, 4)
    """
    ang = np.asarray(angles, dtype=np.float64)
    if ang.shape[-1:] != (2,):
        raise MotionError(param="angles", value=f"shape {ang.shape}", allowed="(..., 2)")
    p = np.broadcast_to(np.asarray(pivot, dtype=np.float64), ang.shape[:-1])
    if out is None:
        out = np.empty((*ang.shape[:-1], 4, 4))
    cx, sx = np.cos(ang[..., 0]), np.sin(ang[..., 0])
    cz, sz = np.cos(ang[..., 1]), np.sin(ang[..., 1])
    # R_X(χ) · R_Z(ψ) = [[cz, -sz, 0], [cx sz, cx cz, -sx], [sx sz, sx cz, cx]]
    out[..., 0, 0] = cz
    out[..., 0, 1] = -sz
    out[..., 0, 2] = 0.0
    out[..., 1, 0] = cx * sz
    out[..., 1, 1] = cx * cz
    out[..., 1, 2] = -sx
    out[..., 2, 0] = sx * sz
    out[..., 2, 1] = sx * cz
    out[..., 2, 2] = cx
    # p − R · p for p = (0, 0, p): the pivot stays put.
    out[..., 0, 3] = 0.0
    out[..., 1, 3] = sx * p
    out[..., 2, 3] = p * (1.0 - cx)
    out[..., 3, :3] = 0.0
    out[..., 3, 3] = 1.0
    return out


class FlutterSet:
    """Flutter and bend of ``L`` leaves, as arrays, and their three noise drives.

    Parameters
    ----------
    pitch, twist, bend, curl : float or array_like of shape (L,)
        The amplitudes P, Q, B, C of each leaf (after the wind and the strengths), rad.
    lag : float
        Seconds the bend lags the pitch.
    step : float
        Seconds between the two reads whose difference is the flutter (its power peaks
        near ``1 / (2 step)``).
    pivot : float or array_like of shape (L,)
        Lamina base along the leaf's Z, metres (petiole length × leaf scale).
    drives : tuple of 3 ChannelDrive
        Noise of the pitch, the twist and the curl, each for ``L`` leaves.
    """

    def __init__(self, *, pitch: ArrayLike, twist: ArrayLike, bend: ArrayLike,
                 curl: ArrayLike, lag: float, step: float, pivot: ArrayLike,
                 drives: tuple[ChannelDrive, ...]) -> None:
        if len(drives) != 3 or not all(isinstance(d, ChannelDrive) for d in drives):
            raise MotionError("drives must be three ChannelDrive objects (pitch, twist, curl)")
        n = len(drives[0])
        if any(len(d) != n for d in drives):
            raise MotionError(f"drives must all cover the same leaves, got "
                              f"{[len(d) for d in drives]}")
        self.n = n
        self.pitch = _leaf_array("pitch", pitch, n, lo=0.0, hi=math.pi / 2)
        self.twist = _leaf_array("twist", twist, n, lo=0.0, hi=math.pi / 2)
        self.bend = _leaf_array("bend", bend, n, lo=0.0, hi=math.pi / 2)
        self.curl = _leaf_array("curl", curl, n, lo=0.0, hi=math.pi)
        self.lag = check_real("lag", lag, lo=0.0, hi=1.0, error=MotionError)
        self.step = check_real("step", step, lo=0.0, hi=1.0, lo_open=True, error=MotionError)
        self.pivot = _leaf_array("pivot", pivot, n, lo=0.0)
        self.drives = tuple(drives)

    def __len__(self) -> int:
        return self.n

    def take(self, indices: ArrayLike) -> FlutterSet:
        """The same flutter for the leaves ``indices`` only (their own drives and
        amplitudes): ``take(i).evaluate(t)`` is ``evaluate(t)`` at rows ``i``."""
        i = np.asarray(indices, dtype=np.intp)
        return FlutterSet(pitch=self.pitch[i], twist=self.twist[i], bend=self.bend[i],
                          curl=self.curl[i], lag=self.lag, step=self.step,
                          pivot=self.pivot[i], drives=tuple(d.take(i) for d in self.drives))

    def evaluate(self, times: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The flutter angles (χ, ψ) and the bend parameters (bend, curl) at ``times``.

        Returns
        -------
        flutter : ndarray of shape (L, T, 2)
        bend : ndarray of shape (L, T, 2)
        """
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise MotionError(param="times", value=f"shape {t.shape}",
                              allowed="a finite 1-D array")
        fl = np.empty((self.n, t.size, 2))
        fl[..., 0] = self.pitch[:, None] * self._band(0, t)
        fl[..., 1] = self.twist[:, None] * self._band(1, t)
        bd = np.empty((self.n, t.size, 2))
        bd[..., 0] = -self.bend[:, None] * self._band(0, t - self.lag)
        bd[..., 1] = self.curl[:, None] * (0.5 + 0.5 * self.drives[2](t))
        return fl, bd

    def _band(self, k: int, t: NDArray) -> NDArray:
        """``(N(t) − N(t − step)) / 2`` of drive ``k``: its increments, |·| ≤ 1."""
        d = self.drives[k]
        return 0.5 * (d(t) - d(t - self.step))

    def mats(self, flutter: NDArray) -> NDArray[np.float64]:
        """``F`` (L, T, 4, 4) of flutter angles (L, T, 2) (:func:`mat_flutter`)."""
        return mat_flutter(flutter, self.pivot[:, None])


def build_flutter(n: int, params: FlutterParams, *, speed: float, pivot: ArrayLike,
                  rng: int = 0, bank_size: int = 8, variation: float = 0.2,
                  loop: float | None = None) -> FlutterSet | None:
    """The :class:`FlutterSet` of ``n`` leaves in a wind of ``speed`` m/s, or None when
    ``params`` switch both parts off (the rig is then exactly the paper's).

    Amplitudes: ``P = flutter · pitch · φ(v)``, ``Q = flutter · twist · φ(v)`` and
    ``B = bend · bend_angle · φ(v)`` (:func:`flutter_factor`, each capped at π/4),
    ``C = bend · curl_angle · r(v)`` (:func:`reconfiguration`), each spread per leaf by
    ``1 ± variation`` from the seed. Every leaf reads one of ``bank_size`` channels per
    part at its own time offset (drawn from ``rng``), so neighbours differ.
    """
    from leafwind.motion.wind import _looped, _seed_int

    if params.off:
        return None
    phi = flutter_factor(speed)
    r = reconfiguration(speed)
    g = np.random.default_rng(np.random.SeedSequence([int(rng), 41]))
    spread = 1.0 + variation * g.uniform(-1.0, 1.0, size=(4, n)) if n > 1 else np.ones((4, n))
    cap = ANGLE_CAP
    pitch = np.minimum(params.flutter * params.pitch * phi * spread[0], cap)
    twist = np.minimum(params.flutter * params.twist * phi * spread[1], cap)
    bend = np.minimum(params.bend * params.bend_angle * phi * spread[2], cap)
    curl = np.minimum(params.bend * params.curl_angle * r * spread[3], math.pi)
    k = max(1, min(int(bank_size), n))
    drives = []
    for axis, spec in enumerate((params.pitch_channel, params.twist_channel,
                                 params.curl_channel)):
        spec = _looped(spec, loop)
        if n == 1:
            bank = (spec.channel(),)
            index = np.zeros(1, dtype=np.intp)
            offset = np.zeros(1)
        else:
            bank = tuple(replace(spec, seed=_seed_int(int(rng), spec.seed, 50 + axis, j))
                         .channel() for j in range(k))
            index = (np.arange(n) * k // n).astype(np.intp)
            og = np.random.default_rng(np.random.SeedSequence([int(rng), 150 + axis]))
            offset = spec.period * og.random(n)
        drives.append(ChannelDrive(bank, index, offset))
    return FlutterSet(pitch=pitch, twist=twist, bend=bend, curl=curl, lag=params.lag,
                      step=params.step, pivot=pivot, drives=tuple(drives))


def _sinc(a: NDArray) -> NDArray:
    small = np.abs(a) < 1e-4
    safe = np.where(small, 1.0, a)
    return np.where(small, 1.0 - a * a / 6.0, np.sin(safe) / safe)


def bend_lamina(positions: ArrayLike, params: ArrayLike, *, base: float, length: float,
                width: float, normals: ArrayLike | None = None
                ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The lamina deformed by a bend and a curl: the blade's per-vertex function.

    A vertex at ``(x, y, z)`` of the rest lamina (X across, Y its normal, Z along the
    midrib from the lamina's base at ``z = base``) is moved in two isometric steps:

    1. curl: the cross-section rolls into a circular arc towards +Y, the margin (at
       ``|x| = width``) turning by ``curl``: angle ``φ = curl · |x| / width``;
    2. bend: the midrib bends into a circular arc in the Y-Z plane turning by ``bend``
       over ``length`` (positive: the tip towards +Y), the section carried along.

    Distances along the midrib and across it are kept; ``bend = curl = 0`` is the
    identity. The same function runs per vertex in the renderer's vertex shader
    (``leafwind.render.shaders.BEND_GLSL``).

    Parameters
    ----------
    positions : array_like of shape (V, 3)
        Rest vertices in the lamina's model frame (the mesh's units).
    params : array_like of shape (..., 2)
        (bend, curl), radians, per leaf (and frame): :attr:`Poses.bend`.
    base, length, width : float
        The lamina's base along Z, its length and its half width (mesh units).
    normals : array_like of shape (V, 3), optional
        Rest normals, turned with the surface.

    Returns
    -------
    ndarray of shape (..., V, 3), or (positions, normals) when ``normals`` is given.
    """
    p = np.asarray(positions, dtype=np.float64)
    prm = np.asarray(params, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise MotionError(param="positions", value=f"shape {p.shape}", allowed="(V, 3)")
    if prm.shape[-1:] != (2,):
        raise MotionError(param="params", value=f"shape {prm.shape}", allowed="(..., 2)")
    check_real("length", length, lo=0.0, lo_open=True, error=MotionError)
    check_real("width", width, lo=0.0, lo_open=True, error=MotionError)
    lead = prm.shape[:-1]
    bend = prm[..., 0][..., None]
    curl = prm[..., 1][..., None]
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    ax = np.abs(x)
    sg = np.where(x < 0.0, -1.0, 1.0)
    phi = curl * (ax / width)
    cp, sp = np.cos(phi), np.sin(phi)
    # 1. curl: the point at arc length |x| on a circle of turn φ, its own y along the
    # turned normal (-sg sin φ, cos φ).
    x1 = sg * ax * _sinc(phi) - y * sg * sp
    y1 = ax * np.sin(phi / 2) * _sinc(phi / 2) + y * cp
    # 2. bend: arc length d along the midrib (none below the base).
    d = np.maximum(z - base, 0.0)
    alpha = bend * (d / length)
    ca, sa = np.cos(alpha), np.sin(alpha)
    zm = base + np.minimum(z - base, 0.0) + d * _sinc(alpha)
    ym = d * np.sin(alpha / 2) * _sinc(alpha / 2)
    out = np.empty((*lead, p.shape[0], 3))
    out[..., 0] = x1
    out[..., 1] = ym + y1 * ca
    out[..., 2] = zm - y1 * sa
    if normals is None:
        return out
    nv = np.asarray(normals, dtype=np.float64)
    nx0, ny0, nz0 = nv[:, 0], nv[:, 1], nv[:, 2]
    s2 = sg * sp
    nx1 = nx0 * cp - ny0 * s2
    ny1 = nx0 * s2 + ny0 * cp
    nrm = np.empty_like(out)
    nrm[..., 0] = nx1
    nrm[..., 1] = ny1 * ca + nz0 * sa
    nrm[..., 2] = -ny1 * sa + nz0 * ca
    return out, nrm
