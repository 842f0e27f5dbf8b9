"""The ground's detail texture and the sky's radiance: GL-free numpy, for the sky pass.

The renderer ray-casts the ground plane in the sky pass; its grass and soil come from one
tileable texture sampled at four scales (0.25 m to 90 m, see ``shaders.SKY_FRAGMENT``),
each through the texture's mip chain at the pixel's footprint, so what is smaller than a
pixel averages away instead of shimmering. :func:`sky_radiance` is the numpy reference of
the shader's sky (``LIGHT_GLSL``'s ``sky_radiance``), from which the renderer takes the sky
light on the scene (:func:`sky_irradiance`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._rng import as_generator

__all__ = ["default_ground_texture", "ground_texture", "sky_irradiance", "sky_radiance"]

#: Henyey-Greenstein asymmetry of the haze around the sun (as in the shader).
HAZE_G = 0.76


def _fbm(rng: np.random.Generator, n: int, beta: float, k_min: float) -> NDArray[np.float64]:
    """Periodic 1/f^beta noise on an n x n torus (white noise shaped in Fourier space),
    zero mean, unit standard deviation; wavelengths longer than n / k_min are left out."""
    white = rng.standard_normal((n, n))
    f = np.fft.fftfreq(n) * n
    k = np.hypot(f[:, None], f[None, :])
    amp = np.where(k >= k_min, np.maximum(k, 1.0) ** (-beta / 2), 0.0)
    out = np.fft.ifft2(np.fft.fft2(white) * amp).real
    return (out - out.mean()) / max(out.std(), 1e-12)


def _blades(rng: np.random.Generator, n: int, count: int) -> NDArray[np.float64]:
    """Grass blades seen from above: ``count`` thin bright strokes of random direction,
    length and brightness over a darker floor, drawn on the torus (so the tile repeats
    without a seam), softened by a small blur against aliasing inside the texture."""
    img = np.full((n, n), 0.18)
    x0 = rng.uniform(0, n, count)
    y0 = rng.uniform(0, n, count)
    ang = rng.uniform(0, np.pi, count)
    length = rng.uniform(0.025, 0.09, count) * n
    bright = rng.uniform(0.45, 1.0, count)
    steps = np.linspace(0.0, 1.0, int(0.09 * n * 2) + 1)
    # A blade tapers to its tip: brightness falls along it, and it is drawn 2 px wide
    # over its first half.
    for w in (0.0, 0.7):
        reach = steps if w == 0.0 else steps[: len(steps) // 2]
        xs = x0[:, None] + np.cos(ang)[:, None] * length[:, None] * reach[None, :] \
            - np.sin(ang)[:, None] * w
        ys = y0[:, None] + np.sin(ang)[:, None] * length[:, None] * reach[None, :] \
            + np.cos(ang)[:, None] * w
        val = bright[:, None] * (1.0 - 0.5 * reach[None, :])
        ix = np.floor(xs).astype(np.intp) % n
        iy = np.floor(ys).astype(np.intp) % n
        np.maximum.at(img, (iy.ravel(), ix.ravel()), val.ravel())
    f = np.fft.fftfreq(n)
    blur = np.exp(-2 * (np.pi * 0.6) ** 2 * (f[:, None] ** 2 + f[None, :] ** 2))
    return np.fft.ifft2(np.fft.fft2(img) * blur).real


def ground_texture(resolution: int = 512, *, rng: object = 0) -> NDArray[np.uint8]:
    """The ground's tileable detail texture, ``(resolution, resolution, 4)`` uint8.

    Channels (each tiles seamlessly, each with mean 0.5 so that its mip chain's last
    level, what a pixel far away sees, leaves the ground's mean colour alone):

    - R: grass blades seen from above (thin bright strokes on a darker floor);
    - G: clumps, 1/f^2 noise;
    - B: patches of lush and dry grass, 1/f^2.4 noise;
    - A: where the soil shows through, 1/f^2 noise.

    Parameters
    ----------
    resolution : int
        Texels a side (a power of two keeps the mip chain exact).
    rng : int, numpy.random.Generator or None
        Seeds the texture; the same seed gives the same bytes.

    Returns
    -------
    ndarray of shape (resolution, resolution, 4), uint8
    """
    g = as_generator(rng)
    n = int(resolution)
    blades = _blades(g, n, int(0.024 * n * n))
    chans = [blades]
    for beta in (2.0, 2.4, 2.0):
        chans.append(0.5 + 0.2 * _fbm(g, n, beta, 1.0))
    out = np.empty((n, n, 4))
    for i, c in enumerate(chans):
        c = np.clip(c - c.mean() + 0.5, 0.0, 1.0)
        out[..., i] = c - c.mean() + 0.5  # the clip moved the mean: centre it again
    return np.clip(np.rint(out * 255), 0, 255).astype(np.uint8)


@lru_cache(maxsize=2)
def default_ground_texture(resolution: int = 512) -> NDArray[np.uint8]:
    """:func:`ground_texture` with seed 0, made once per process (about a second) and
    shared by every renderer: read-only."""
    tex = ground_texture(resolution, rng=0)
    tex.flags.writeable = False
    return tex


def sky_radiance(dirs: ArrayLike, *, sun_direction: ArrayLike, sun_color: ArrayLike,
                 zenith: ArrayLike, horizon: ArrayLike,
                 ground_color: ArrayLike) -> NDArray[np.float64]:
    """The sky's linear RGB radiance along unit directions, the sun's disc left out.

    The numpy reference of the sky pass: a zenith-to-horizon gradient by the cube of
    ``1 - y`` (the air mass grows toward the horizon), a Rayleigh phase ``0.85 + 0.15
    mu^2`` and single scattering by haze around the sun (Henyey-Greenstein, g = 0.76),
    strongest low down; below the horizon it darkens toward the ground.

    Parameters
    ----------
    dirs : array_like of shape (..., 3)
        Unit view directions (+Y up).
    sun_direction : array_like of shape (3,)
        Unit vector towards the sun.
    sun_color, zenith, horizon, ground_color : array_like of shape (3,)
        Linear RGB.

    Returns
    -------
    ndarray of shape (..., 3)

    References
    ----------
    Henyey, L. G. and Greenstein, J. L. (1941), "Diffuse radiation in the galaxy",
    Astrophysical Journal 93, 70-83.
    """
    d = np.asarray(dirs, dtype=np.float64)
    s = np.asarray(sun_direction, dtype=np.float64)
    h = np.maximum(d[..., 1:2], 0.0)
    air = (1.0 - h) ** 3
    c = np.asarray(zenith) + (np.asarray(horizon) - np.asarray(zenith)) * air
    mu = (d @ s)[..., None]
    c = c * (0.85 + 0.15 * mu * mu)
    g = HAZE_G
    hg = (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * mu) ** 1.5)
    c = c + np.asarray(sun_color) * hg * (0.10 + 0.12 * air)
    below = np.clip(-d[..., 1:2] / 0.25, 0.0, 1.0)
    below = below * below * (3 - 2 * below)  # smoothstep(0, -0.25, y)
    return c + (2.0 * np.asarray(ground_color) - c) * below


def sky_irradiance(**sky: ArrayLike) -> NDArray[np.float64]:
    """The sky's light on an upward-facing surface, as the radiance of a uniform sky that
    gives the same irradiance: ``E / pi``, ``(3,)`` linear RGB (a Lambertian surface of
    albedo ``a`` then has radiance ``a * E / pi``). A cosine-weighted mean of
    :func:`sky_radiance` over the upper hemisphere (keywords as there), by quadrature."""
    n = 48
    # Cosine-weighted hemisphere: y = sqrt(1 - u), uniform u and azimuth.
    u = (np.arange(n) + 0.5) / n
    phi = 2 * np.pi * (np.arange(2 * n) + 0.5) / (2 * n)
    y = np.sqrt(1 - u)[:, None]
    r = np.sqrt(u)[:, None]
    dirs = np.stack(np.broadcast_arrays(r * np.cos(phi), y, r * np.sin(phi)), axis=-1)
    return sky_radiance(dirs.reshape(-1, 3), **sky).mean(axis=0)
