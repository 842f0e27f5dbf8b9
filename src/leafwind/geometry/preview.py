"""A preview figure of a leaf's geometry: outline, triangulation, texture with uvs."""

from __future__ import annotations

import io

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind.geometry.lamina import lamina_triangulation
from leafwind.geometry.outline import normalize_outline
from leafwind.geometry.uv import TextureFrame

__all__ = ["preview_png"]


def preview_png(
    outline: ArrayLike,
    texture: NDArray[np.uint8],
    *,
    detail: int = 0,
    fold: float = 0.0,
    frame: TextureFrame | None = None,
    dpi: int = 110,
) -> bytes:
    """PNG bytes of three panels: key points, triangulation, texture with the uv mesh.

    All panels show the upper side seen from above, tip up (so local +X points left).
    """
    from matplotlib.figure import Figure

    ring = normalize_outline(outline)
    frame = frame or TextureFrame.around(ring)
    pts, tri = lamina_triangulation(ring, detail=detail, fold=fold)
    fig = Figure(figsize=(10, 4.6), dpi=dpi)
    axes = fig.subplots(1, 3)
    closed = np.vstack([ring, ring[:1]])
    ax = axes[0]
    ax.plot(-closed[:, 0] * 100, closed[:, 1] * 100, "-", color="0.3", lw=1)
    ax.plot(-ring[:, 0] * 100, ring[:, 1] * 100, "o", ms=3, color="C0")
    ax.plot([0], [0], "s", color="C3", ms=5, label="attachment")
    ax.set_title(f"outline: {len(ring)} key points")
    ax.set_xlabel("−u (cm)")
    ax.set_ylabel("v along midrib (cm)")
    ax.legend(loc="lower right", fontsize=7)
    ax = axes[1]
    ax.triplot(-pts[:, 0] * 100, pts[:, 1] * 100, tri, lw=0.5, color="C0")
    ax.set_title(f"lamina: {len(tri)} triangles per side")
    ax.set_xlabel("−u (cm)")
    ax = axes[2]
    h, w = texture.shape[:2]
    checker = ((np.indices((h, w)) // 16).sum(axis=0) % 2)[..., None] * 40 + 200
    a = texture[..., 3:4] / 255.0
    ax.imshow((texture[..., :3] * a + checker * (1 - a)).astype(np.uint8))
    st = frame.uv(pts) * [w, h]
    ax.triplot(st[:, 0] - 0.5, st[:, 1] - 0.5, tri, lw=0.4, color="white", alpha=0.7)
    ax.set_title(f"texture {w}×{h} with uvs")
    for ax in axes[:2]:
        ax.set_aspect("equal")
    axes[2].set_axis_off()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
