"""Trees in the renderer: posed by the GPU pose pass, bark tapered, standing on the ground."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.motion import TREE_PRESETS
from leafwind.render import Camera, Renderer
from leafwind.scene import Scene
from leafwind.scene.config import parse_scene_config


def _scene(**layout) -> Scene:
    return Scene(parse_scene_config({"layout": layout, "wind": {"preset": "fresh-breeze"}}))


@pytest.mark.parametrize("layout", [
    *(pytest.param({"kind": "tree", "preset": p, "count": 24},
                   marks=[] if p == "cornus-walteri" else [pytest.mark.slow])
      for p in TREE_PRESETS),
    {"kind": "grove", "trees": 2, "count": 12},
])
def test_trees_are_posed_on_the_gpu_like_the_cpu(gl, layout):
    sc = _scene(**layout)
    r = Renderer(sc, size=(32, 32), motion="gpu", ctx=gl, samples=0, shadow_size=256)
    try:
        assert r.motion_used == "gpu", r.motion_fallback
        s = np.asarray(sc.leaf_scale)
        for t in (0.0, 4.7):
            ref = sc.rig.poses(np.array([t])).world[:, 0].copy()
            ref[:, :3, :3] *= s[:, None, None]
            assert np.abs(r.gpu_lamina_matrices(t) - ref).max() < 1e-4
        # The ground of a tree is y = 0, the bounds stop at it.
        assert r.ground_y == 0.0 and r.bounds[0, 1] >= 0.0
    finally:
        r.release()


def test_a_scene_without_a_tree_keeps_its_ground_below_it(gl, scene):
    r = Renderer(scene, size=(32, 32), ctx=gl, samples=0, shadow_size=256)
    try:
        assert r.ground_y < r.bounds[0, 1] - 0.01
    finally:
        r.release()


def _pixel(cam: Camera, aspect: float, size: tuple[int, int], p) -> tuple[int, int]:
    vp = cam.projection(aspect) @ cam.view()
    c = vp @ np.append(np.asarray(p, dtype=np.float64), 1.0)
    ndc = c[:3] / c[3]
    w, h = size
    return int((ndc[0] + 1) / 2 * w), int((1 - ndc[1]) / 2 * h)


def test_the_trunk_meets_the_ground_and_its_shadow(gl, tmp_path):
    """The pixels just beside the trunk's foot: bark above y = 0, ground right below it,
    and the trunk's own shadow starting at its foot (darker than the sunlit ground the
    same distance away on the other side)."""
    sc = _scene(kind="tree", preset="cornus-walteri", count=30)
    size = (200, 150)
    cam = Camera(eye=(0.0, 0.55, 1.6), target=(0.0, 0.25, 0.0), fov=40.0, near=0.05, far=200.0)
    r = Renderer(sc, size=size, ctx=gl, samples=0, shadow_size=2048, camera=cam)
    try:
        img = r.render(0.0).astype(np.float64)
        sun = np.asarray(r.look.sun_direction, dtype=np.float64)
    finally:
        r.release()
    from PIL import Image

    Image.fromarray(img.astype(np.uint8)).save(tmp_path / "trunk_foot.png")
    lum = img @ np.array([0.2126, 0.7152, 0.0722])
    aspect = size[0] / size[1]
    radius = 0.5 * sc.layout.branch_thickness[0]
    # The shadow falls away from the sun: along −(sun's horizontal part).
    away = -np.array([sun[0], 0.0, sun[2]])
    away /= np.linalg.norm(away)
    side = np.array([-away[2], 0.0, away[0]])
    shade, lit = [], []
    for s in (radius + 0.03, radius + 0.06, radius + 0.1):
        x, y = _pixel(cam, aspect, size, s * away)
        shade.append(lum[y, x])
        for sign in (-1, 1):  # the same distance from the foot, off the shadow's line
            q = s * (-0.2 * away + sign * side)
            x, y = _pixel(cam, aspect, size, q / np.linalg.norm(q) * s)
            lit.append(lum[y, x])
    assert np.mean(shade) < 0.8 * np.mean(lit), (shade, lit)
    # Bark right above the foot, ground (not sky) right below the trunk's front.
    xb, yb = _pixel(cam, aspect, size, (0.0, 0.04, radius))
    xg, yg = _pixel(cam, aspect, size, (0.0, 0.0, radius + 0.05))
    sky = img[0].mean(axis=0)
    assert np.linalg.norm(img[yg, xg] - sky) > 40
    assert np.linalg.norm(img[yb, xb] - img[yg, xg]) > 10
