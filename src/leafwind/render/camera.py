"""The camera: a pinhole looking at a target, and framing on a scene's bounds.

Right-handed, +Y up, metres (docs/conventions.md); the view looks down its own −Z, as in
OpenGL and glTF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind.errors import RenderError

__all__ = ["Camera", "frame_bounds", "mat_look_at", "mat_ortho", "mat_perspective", "orbit", "pan",
           "zoom"]


def mat_look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> NDArray:
    """World → view transform, shape (4, 4), camera at ``eye`` looking at ``target``."""
    e = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - e
    n = np.linalg.norm(f)
    if not n > 0:
        raise RenderError(f"camera eye and target must differ, got {e.tolist()}")
    f /= n
    u = np.asarray(up, dtype=np.float64)
    s = np.cross(f, u)
    if np.linalg.norm(s) < 1e-9:
        s = np.cross(f, [0.0, 0.0, 1.0])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ e
    return m


def mat_perspective(fov_y: float, aspect: float, near: float, far: float) -> NDArray:
    """OpenGL projection (clip z in [−w, w]); ``fov_y`` in radians."""
    f = 1.0 / math.tan(fov_y / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def mat_ortho(half_w: float, half_h: float, near: float, far: float) -> NDArray:
    """Orthographic projection of the box [−hw, hw] × [−hh, hh] × [−far, −near] (view)."""
    m = np.eye(4)
    m[0, 0], m[1, 1] = 1 / half_w, 1 / half_h
    m[2, 2] = -2 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


@dataclass(frozen=True)
class Camera:
    """A perspective camera.

    Attributes
    ----------
    eye, target : tuple of 3 floats
        Position and look-at point, metres.
    fov : float
        Vertical field of view, degrees, in (1, 170).
    up : tuple of 3 floats
    near, far : float
        Clip distances, metres (``far`` > ``near`` > 0).
    """

    eye: tuple[float, float, float] = (0.0, 0.3, 1.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fov: float = 35.0
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    near: float = 0.01
    far: float = 200.0

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise RenderError(param=f"camera.{name}", value=getattr(self, name),
                                  allowed="3 finite numbers")
        if not 1.0 < float(self.fov) < 170.0:
            raise RenderError(param="camera.fov", value=self.fov, allowed="in (1, 170) degrees")
        if not 0 < self.near < self.far:
            raise RenderError(f"camera near/far must satisfy 0 < near < far, got "
                              f"{self.near}, {self.far}")

    def view(self) -> NDArray:
        return mat_look_at(self.eye, self.target, self.up)

    def projection(self, aspect: float) -> NDArray:
        return mat_perspective(math.radians(self.fov), aspect, self.near, self.far)

    def distance(self, points: ArrayLike) -> NDArray:
        """Distance of points ``(N, 3)`` from the eye, (N,)."""
        return np.linalg.norm(np.asarray(points, dtype=np.float64) - np.asarray(self.eye), axis=-1)


def frame_bounds(bounds: ArrayLike, *, aspect: float = 16 / 9, fov: float = 35.0,
                 azimuth: float = 25.0, elevation: float = -6.0, margin: float = 1.1,
                 floor: float | None = None) -> Camera:
    """A camera that sees the box ``bounds`` ``[[min], [max]]`` whole, and fills the frame.

    It looks at the box's centre from ``azimuth`` degrees around +Y (0 = from +Z) and
    ``elevation`` degrees above the horizon, at the least distance where all eight corners
    of the box (grown by ``margin`` about its centre) fall inside both the vertical
    (``fov``) and the horizontal field of view. A bounding sphere would leave a thin twig
    or a flat canopy small in the frame.

    The default elevation, a little below the centre, looks up by 6 degrees: the horizon
    falls in the lower third of a 35-degree view and the sky shows behind the subject, as
    a person standing under a tree sees it. With ``floor`` (the ground's height), an eye
    that would be below ``floor`` plus a twentieth of the box's height is raised (the
    elevation increased) until it is not.
    """
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)):
        raise RenderError(param="bounds", value=f"shape {b.shape}", allowed="a finite (2, 3) array")
    centre = b.mean(axis=0)
    half_size = np.maximum((b[1] - b[0]) / 2 * margin, 1e-3)
    radius = float(np.linalg.norm(half_size))
    tan_v = math.tan(math.radians(fov) / 2)
    tan_h = tan_v * aspect
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    corners = signs * half_size  # relative to the centre

    def place(el_deg: float) -> NDArray:
        az, el = math.radians(azimuth), math.radians(el_deg)
        d = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
        right = np.cross((0.0, 1.0, 0.0), d)
        right /= np.linalg.norm(right)
        up = np.cross(d, right)
        depth = corners @ d  # towards the eye
        # A corner at lateral offset x and depth z (towards the eye) is in view when
        # |x| <= (dist - z) tan(half angle): the least such dist over corners and both axes.
        dist = float(np.max(np.maximum(np.abs(corners @ right) / tan_h,
                                       np.abs(corners @ up) / tan_v) + depth))
        return centre + max(dist, 1e-3) * d

    eye = place(elevation)
    if floor is not None:
        lowest = float(floor) + 0.05 * (b[1, 1] - b[0, 1])
        lo, hi = float(elevation), 89.0
        if eye[1] < lowest and place(hi)[1] >= lowest:
            for _ in range(40):  # bisection: the lowest elevation whose eye clears it
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if place(mid)[1] < lowest else (lo, mid)
            eye = place(hi)
    dist = float(np.linalg.norm(eye - centre))
    return Camera(eye=tuple(float(v) for v in eye), target=tuple(float(v) for v in centre),
                  fov=fov, near=max(dist - 4 * radius, dist * 0.02), far=dist + 400 * radius)


# ----------------------------------------------------------------- orbit controls
def _with_eye(camera: Camera, eye: NDArray, target: NDArray) -> Camera:
    from dataclasses import replace

    dist = float(np.linalg.norm(eye - target))
    near = min(camera.near, dist * 0.5)
    far = max(camera.far, dist * 4.0)
    return replace(camera, eye=tuple(float(v) for v in eye),
                   target=tuple(float(v) for v in target), near=near, far=far)


def orbit(camera: Camera, d_azimuth: float, d_elevation: float) -> Camera:
    """Turn the eye about the target: ``d_azimuth`` about +Y, ``d_elevation`` up (radians).

    The distance to the target is kept; the elevation stays within ±89° so the view never
    flips over the pole.
    """
    e = np.asarray(camera.eye, dtype=np.float64)
    c = np.asarray(camera.target, dtype=np.float64)
    d = e - c
    r = float(np.linalg.norm(d))
    az = math.atan2(d[0], d[2]) + d_azimuth
    el = math.asin(np.clip(d[1] / r, -1.0, 1.0)) + d_elevation
    el = float(np.clip(el, -math.radians(89.0), math.radians(89.0)))
    eye = c + r * np.array([math.cos(el) * math.sin(az), math.sin(el),
                            math.cos(el) * math.cos(az)])
    return _with_eye(camera, eye, c)


def pan(camera: Camera, dx: float, dy: float) -> Camera:
    """Move eye and target together by ``dx``, ``dy`` along the view's right and up axes,
    in units of the eye-target distance."""
    v = camera.view()
    right, up = v[0, :3], v[1, :3]
    e = np.asarray(camera.eye, dtype=np.float64)
    c = np.asarray(camera.target, dtype=np.float64)
    r = float(np.linalg.norm(e - c))
    shift = r * (dx * right + dy * up)
    return _with_eye(camera, e + shift, c + shift)


def zoom(camera: Camera, factor: float) -> Camera:
    """Scale the eye-target distance by ``factor`` (> 0; < 1 moves closer)."""
    if not factor > 0:
        raise RenderError(param="factor", value=factor, allowed="> 0")
    e = np.asarray(camera.eye, dtype=np.float64)
    c = np.asarray(camera.target, dtype=np.float64)
    return _with_eye(camera, c + (e - c) * factor, c)
