"""The lamina's texture image: the geometry module's, or a procedural one made here.

The procedural *Cornus walteri* lamina (PAPER.md §1: grey-green, arcuate secondary veins
running towards the tip, entire margin) is painted in the outline's own plane through the
same :class:`~leafwind.geometry.TextureFrame` the mesh's uvs come from, so texture and mesh
agree. The alpha channel is the outline, anti-aliased: the renderer's alpha edges.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["leaf_texture"]


def _smooth_noise(g: np.random.Generator, h: int, w: int, cells: int) -> NDArray:
    from PIL import Image

    small = g.random((cells, max(2, cells * w // max(h, 1))))
    img = Image.fromarray((small * 255).astype(np.uint8)).resize((w, h), Image.BICUBIC)
    return np.asarray(img, dtype=np.float64) / 255.0


def leaf_texture(spec, frame, *, resolution: int = 512, seed: int = 3) -> NDArray[np.uint8]:
    """RGBA texture of the lamina, shape (H, W, 4), uint8, sRGB colour, row 0 = uv t = 0.

    Uses ``leafwind.geometry.leaf_texture(spec, frame=..., resolution=...)`` when the
    geometry module provides it; otherwise paints one here.
    """
    from leafwind import geometry

    provided = getattr(geometry, "leaf_texture", None)
    if callable(provided):  # pragma: no cover - depends on the geometry module's progress
        try:
            img = np.asarray(provided(spec, frame=frame, resolution=resolution))
            if img.ndim == 3 and img.shape[2] == 4:
                if img.dtype != np.uint8:
                    img = np.clip(np.round(img * 255), 0, 255).astype(np.uint8)
                return np.ascontiguousarray(img)
        except TypeError:
            pass
    return _procedural(spec.outline, frame, resolution, seed)


def _procedural(outline: NDArray, frame, resolution: int, seed: int) -> NDArray[np.uint8]:
    from PIL import Image, ImageDraw, ImageFilter

    h, w = frame.shape_for(resolution)
    ss = 3
    mask_img = Image.new("L", (w * ss, h * ss), 0)
    px = frame.to_pixels(outline, w * ss, h * ss)
    ImageDraw.Draw(mask_img).polygon([tuple(p) for p in px], fill=255)
    alpha = np.asarray(mask_img.resize((w, h), Image.BOX), dtype=np.float64) / 255.0
    inside = alpha > 0.02
    # Leaf-plane coordinates of every pixel centre.
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    uv = frame.from_pixels(np.stack([cols, rows], -1), w, h)
    u, v = uv[..., 0], uv[..., 1]
    v0, v1 = float(outline[:, 1].min()), float(outline[:, 1].max())
    length = v1 - v0
    # Half-width of the lamina on every row (the margin), from the mask.
    half = np.zeros(h)
    for r in range(h):
        idx = np.flatnonzero(inside[r])
        if idx.size:
            half[r] = max(abs(u[r, idx[0]]), abs(u[r, idx[-1]]), 1e-4)
    half = np.maximum(half, 1e-4)[:, None]
    q = np.clip(np.abs(u) / half, 0.0, 1.2)
    s = (v - v0) / length  # 0 at the base, 1 at the tip
    # Arcuate secondary veins: leave the midrib and bend towards the tip, parallel to the
    # margin near it (the Cornus habit).
    phi = s - 0.42 * q ** 1.5
    n_veins = 6
    k = np.round((phi - 0.08) * n_veins / 0.78)
    k = np.clip(k, 0, n_veins - 1)
    nearest = 0.08 + k * 0.78 / n_veins
    width_px = 1.6 / h
    vein = np.exp(-(((phi - nearest) / (width_px * 1.3)) ** 2)) * (q > 0.03)
    vein *= np.clip((0.93 - q) / 0.2, 0, 1) * np.clip((0.97 - s) / 0.15, 0, 1)
    midrib_w = (2.4 - 1.6 * s) * (length / h) * 0.9
    midrib = np.exp(-((u / midrib_w) ** 2)) * np.clip((0.99 - s) / 0.1, 0, 1)
    g = np.random.default_rng(seed)
    n1 = _smooth_noise(g, h, w, 6)
    n2 = _smooth_noise(g, h, w, 24)
    base = np.array([52.0, 84.0, 34.0])
    edge = np.array([66.0, 92.0, 36.0])
    vein_c = np.array([118.0, 142.0, 72.0])
    mid_c = np.array([158.0, 168.0, 98.0])
    col = base + (edge - base) * (q[..., None] ** 2)
    col = col * (0.88 + 0.2 * n1[..., None] + 0.08 * (n2[..., None] - 0.5))
    # Between the veins the lamina bulges a little: lighter centres, darker along veins.
    col = col * (1.0 + 0.06 * (1.0 - vein[..., None]))
    col = col + (vein_c - col) * (0.75 * vein[..., None])
    col = col + (mid_c - col) * (0.9 * midrib[..., None])
    rgba = np.empty((h, w, 4), dtype=np.uint8)
    rgba[..., :3] = np.clip(col, 0, 255).astype(np.uint8)
    # Pad the colour outwards so mipmaps do not bleed black into the margin.
    rgb = Image.fromarray(rgba[..., :3])
    dil = rgb.filter(ImageFilter.MaxFilter(9))
    out = np.where(inside[..., None], rgba[..., :3], np.asarray(dil))
    rgba[..., :3] = out
    rgba[..., 3] = np.clip(alpha * 255, 0, 255).astype(np.uint8)
    return rgba
