from __future__ import annotations

import numpy as np
import pytest

from leafwind.errors import GeometryError
from leafwind.geometry import TextureFrame, default_outline, lamina_mesh
from leafwind.geometry.texture import leaf_texture

from .conftest import OUTLINES, point_in_polygon


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return np.logical_and(a, b).sum() / np.logical_or(a, b).sum()


@pytest.mark.parametrize("name", ["default", "lobed"])
def test_alpha_is_the_outline(name):
    o = default_outline() if name == "default" else OUTLINES[name]
    frame = TextureFrame.around(o, margin=0.05)
    tex = leaf_texture(o, resolution=200, frame=frame, rng=3)
    h, w, _ = tex.shape
    assert tex.dtype == np.uint8 and tex.shape[2] == 4
    assert max(h, w) == 200
    # Pixel centres mapped back into the lamina plane, tested against the polygon.
    cc, rr = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    uv = frame.from_pixels(np.stack([cc, rr], axis=-1).reshape(-1, 2), w, h)
    inside = point_in_polygon(uv, o).reshape(h, w)
    assert _iou(tex[..., 3] >= 128, inside) > 0.99
    # Coverage sums to the outline's area in pixels.
    px_area = frame.width * frame.height / (w * h)
    from leafwind.geometry import polygon_area

    assert tex[..., 3].sum() / 255 * px_area == pytest.approx(polygon_area(o), rel=0.01)


def test_mesh_uvs_land_on_opaque_texels():
    o = default_outline()
    m = lamina_mesh(o, detail=6, sides="upper")
    tex = leaf_texture(o, resolution=256)
    h, w, _ = tex.shape
    assert np.all((m.uvs >= 0) & (m.uvs <= 1))
    # Interior vertices (not on the margin) sample fully opaque texels.
    interior = m.uvs[len(o):]
    px = np.minimum((interior * [w, h]).astype(int), [w - 1, h - 1])
    a = tex[px[:, 1], px[:, 0], 3]
    assert np.mean(a > 0) > 0.97


def test_deterministic_and_sides():
    o = default_outline()
    a = leaf_texture(o, resolution=128, rng=11)
    b = leaf_texture(o, resolution=128, rng=11)
    c = leaf_texture(o, resolution=128, rng=12)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    low = leaf_texture(o, resolution=128, rng=11, side="lower")
    assert np.array_equal(low[..., 3], a[..., 3])  # one frame, one alpha
    inside = a[..., 3] == 255
    lum = lambda im: (im[..., :3].astype(float) @ [0.2126, 0.7152, 0.0722])[inside]  # noqa: E731
    assert lum(low).mean() > lum(a).mean() + 30  # paler underside
    up = a[..., :3][inside].astype(float).mean(axis=0)
    assert up[1] > up[0] and up[1] > up[2]  # green
    assert up[1] - up[0] < 40  # greyish: not a saturated green


def test_midrib_and_vein_pairs_are_drawn():
    o = default_outline()
    tex = leaf_texture(o, resolution=400, rng=5, vein_pairs=6).astype(float)
    h, w, _ = tex.shape
    frame = TextureFrame.around(o)
    lum = tex[..., :3] @ [0.2126, 0.7152, 0.0722]
    # The midrib (u = 0) column is lighter than the blade beside it.
    col0 = int(frame.to_pixels([[0.0, 0.0]], w, h)[0, 0])
    rows = slice(int(0.3 * h), int(0.8 * h))
    assert lum[rows, col0].mean() > lum[rows, col0 + w // 8].mean() + 10
    # Along a line parallel to the midrib at 45 % of the half-width, veins show as peaks.
    u = 0.45 * o[:, 0].max()
    c = int(frame.to_pixels([[u, 0.0]], w, h)[0, 0])
    prof = lum[int(0.15 * h):int(0.95 * h), c - 1:c + 2].mean(axis=1)
    base = np.median(prof)
    peaks = np.flatnonzero((prof[1:-1] > base + 8) & (prof[1:-1] >= prof[:-2])
                           & (prof[1:-1] >= prof[2:]))
    groups = np.count_nonzero(np.diff(peaks) > 3) + (len(peaks) > 0)
    assert 4 <= groups <= 9


@pytest.mark.parametrize("kw", [{"side": "top"}, {"resolution": 4}, {"vein_pairs": 9},
                                {"frame": (0, 1, 0, 1)}, {"rng": -1}])
def test_bad_parameters(kw):
    with pytest.raises(Exception) as err:
        leaf_texture(default_outline(), **kw)
    from leafwind.errors import LeafwindError

    assert isinstance(err.value, LeafwindError)
    if "rng" not in kw:
        assert isinstance(err.value, GeometryError)
