"""The filmic look from rendered pixels: sky and horizon in the default framings, soft
shadows, leaves lit through, the tone curve and the sRGB encoding, the ground, and the
three levels of detail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from leafwind.errors import RenderError
from leafwind.render import Camera, Look, Renderer, frame_bounds
from leafwind.render.ground import ground_texture, sky_radiance

SIZE = (160, 120)
LUM = np.array([0.2126, 0.7152, 0.0722])


def _linear(img: np.ndarray) -> np.ndarray:
    """8-bit sRGB → linear RGB (the inverse of the piecewise sRGB encoding)."""
    c = np.asarray(img, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _bare(r: Renderer, t: float) -> np.ndarray:
    """The frame without the plant: sky and ground only."""
    saved = r._vaos
    r._vaos = []
    try:
        return r.render(t)
    finally:
        r._vaos = saved


def test_default_single_leaf_frame_shows_sky_above_a_horizon_in_the_lower_part(gl, scene):
    r = Renderer(scene, size=SIZE, ctx=gl, samples=0, shadow_size=256)
    img = _bare(r, 0.0).astype(float)
    blue = img[..., 2] > img[..., 0] + 10  # the sky: bluer than red; the ground is not
    rows = blue.mean(axis=1)
    assert rows[: SIZE[1] // 2].min() > 0.95, "the upper half is sky"
    assert rows[-10:].max() < 0.05, "the bottom is ground"
    horizon = int(np.argmax(rows < 0.5))
    assert 0.55 * SIZE[1] < horizon < 0.8 * SIZE[1], horizon
    # The zenith side of the sky is a deeper blue than the haze at the horizon.
    top, low = img[0].mean(0), img[horizon - 3].mean(0)
    assert top[2] - top[0] > low[2] - low[0] + 5


def test_frame_bounds_looks_up_and_keeps_the_eye_above_the_floor():
    box = np.array([[-2.0, 0.0, -2.0], [2.0, 4.0, 2.0]])
    cam = frame_bounds(box, aspect=16 / 9)
    f = np.subtract(cam.target, cam.eye)
    pitch = math.degrees(math.asin(f[1] / np.linalg.norm(f)))
    assert pitch == pytest.approx(6.0)
    # The horizon's row: a far point at eye height straight ahead, 1/3 up from the bottom.
    far = np.asarray(cam.eye) + 1e4 * np.array([f[0], 0.0, f[2]])
    clip = cam.projection(16 / 9) @ cam.view() @ np.append(far, 1.0)
    y = clip[1] / clip[3]
    assert -0.4 < y < -0.25
    # A flat, wide box just above the floor: looking up would put the eye under it.
    flat = np.array([[-10.0, 0.1, -10.0], [10.0, 0.6, 10.0]])
    assert frame_bounds(flat).eye[1] < 0.0
    raised = frame_bounds(flat, floor=0.0)
    assert raised.eye[1] >= 0.05 * 0.5 - 1e-9


def _lum_on_off(gl, scene, look: Look) -> tuple[np.ndarray, np.ndarray]:
    cam = Camera(eye=(0.08, 0.9, 0.02), target=(0.08, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=30)
    kw = dict(size=SIZE, ctx=gl, camera=cam, samples=0, shadow_size=1024, look=look)
    a = _linear(Renderer(scene, **kw).render(1.0)) @ LUM
    b = _linear(Renderer(scene, shadows=False, **kw).render(1.0)) @ LUM
    return a, b


def test_shadows_on_the_ground_are_dark_but_not_black(gl, scene):
    # Seen from above: ground in the leaf's shadow against the same ground lit (the frame
    # without shadows), in linear luminance, the umbra (the darkest part) included.
    a, b = _lum_on_off(gl, scene, Look())
    shade = (b - a) / b
    umbra = shade > 0.8 * shade.max()
    assert umbra.sum() > 30
    ratio = b[umbra] / a[umbra]
    assert ratio.max() <= 3.0, ratio.max()
    assert ratio.min() > 1.8, "a shadow there"
    # The classic look's shadows are darker: the sky light is what changed.
    ca, cb = _lum_on_off(gl, scene, Look.classic())
    cshade = (cb - ca) / cb
    cumbra = cshade > 0.8 * cshade.max()
    assert (cb[cumbra] / ca[cumbra]).max() > ratio.max() + 0.2


def test_a_back_lit_leaf_glows_yellow_green(gl, scene):
    # The eye on the far side of the leaf from the sun, looking toward it: the leaf's
    # visible face is the one the sun does not reach, lit through the lamina.
    look = Look(ground=False)
    sun = np.asarray(look.sun_direction) / np.linalg.norm(look.sun_direction)
    centre = np.array([0.14, 0.03, 0.0])
    eye = centre - 0.28 * sun
    cam = Camera(eye=tuple(eye), target=tuple(centre), fov=40)
    kw = dict(size=SIZE, ctx=gl, camera=cam, samples=0, shadow_size=512)
    lit = Renderer(scene, look=look, **kw)
    dark = Renderer(scene, look=Look(ground=False, leaf_transmission=(0.0, 0.0, 0.0)), **kw)
    a, b = lit.render(1.0), dark.render(1.0)
    leaf = np.abs(a.astype(int) - _bare(lit, 1.0).astype(int)).sum(-1) > 30
    leaf &= np.abs(b.astype(int) - _bare(dark, 1.0).astype(int)).sum(-1) > 30
    assert leaf.sum() > 100
    la, lb = _linear(a[leaf]).mean(0), _linear(b[leaf]).mean(0)
    assert la @ LUM > 1.5 * (lb @ LUM), (la, lb)
    gain = la - lb
    assert gain[1] > gain[0] > gain[2] >= 0.0, gain  # green, then red: yellow-green
    r, g, bl = la
    assert g > r > bl


def _pixel_dirs(cam: Camera, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    inv = np.linalg.inv(cam.projection(w / h) @ cam.view())
    x = (np.arange(w) + 0.5) / w * 2 - 1
    y = 1 - (np.arange(h) + 0.5) / h * 2  # row 0 at the top
    X, Y = np.meshgrid(x, y)
    def unproject(z):
        p = np.stack([X, Y, np.full_like(X, z), np.ones_like(X)], -1) @ inv.T
        return p[..., :3] / p[..., 3:]
    d = unproject(1.0) - unproject(-1.0)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def test_sky_pixels_are_the_sky_model_tone_mapped_and_srgb_encoded(gl, scene):
    # The sky pass against its numpy reference: radiance, exposure, ACES fitted
    # (Narkowicz 2015), the piecewise sRGB encoding and the half-step dither.
    look = Look(ground=False, exposure=1.2)
    cam = Camera(eye=(0.0, 0.0, 0.0), target=(-0.3, 0.35, -1.0), fov=60)
    r = Renderer(scene, size=SIZE, ctx=gl, camera=cam, samples=0, shadow_size=256, look=look)
    got = _bare(r, 0.0).astype(float)
    d = _pixel_dirs(cam, SIZE)
    sun = np.asarray(look.sun_direction) / np.linalg.norm(look.sun_direction)
    rad = sky_radiance(d, sun_direction=sun, sun_color=look.sun_color, zenith=look.sky_zenith,
                       horizon=look.sky_horizon, ground_color=look.ground_color)
    x = rad * look.exposure
    aces = np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0, 1)
    fx, fy = np.meshgrid(np.arange(SIZE[0]) + 0.5, SIZE[1] - np.arange(SIZE[1]) - 0.5)
    ign = np.modf(52.9829189 * np.modf(0.06711056 * fx + 0.00583715 * fy)[0])[0]
    dither = (ign - 0.5)[..., None] / 255
    srgb = np.where(aces <= 0.0031308, 12.92 * aces, 1.055 * aces ** (1 / 2.4) - 0.055)
    away = (d @ sun) < math.cos(math.radians(3 * look.sun_size))  # off the sun's disc
    ref = np.clip(srgb + dither, 0, 1) * 255
    err = np.abs(got - ref)[away]
    assert err.mean() < 0.6 and err.max() <= 2.0, (err.mean(), err.max())
    # A 2.2 power in place of the sRGB curve is measurably off.
    gamma = np.clip(aces ** (1 / 2.2) + dither, 0, 1) * 255
    assert np.abs(got - gamma)[away].mean() > err.mean() + 0.5


def test_ground_texture_tiles_with_mid_grey_means():
    tex = ground_texture(128, rng=3)
    assert tex.shape == (128, 128, 4) and tex.dtype == np.uint8
    assert np.array_equal(tex, ground_texture(128, rng=3))
    f = tex.astype(float) / 255
    assert np.allclose(f.mean(axis=(0, 1)), 0.5, atol=0.01)
    # No seam: the step across the wrap is like any step inside the tile.
    inside = np.abs(np.diff(f, axis=0)).mean(axis=(0, 1))
    seam = np.abs(f[0] - f[-1]).mean(axis=0)
    assert np.all(seam < 1.5 * inside + 0.01)


@pytest.mark.slow
def test_ground_is_sharp_near_the_eye_and_calm_far_away(gl, scene):
    # A standing eye looking along the ground: fine detail near the bottom of the frame,
    # the far ground filtered to its mean (no sub-pixel noise), hazing into the sky.
    cam = Camera(eye=(0.0, 1.6, 0.0), target=(0.0, 1.2, -4.0), fov=50)
    kw = dict(size=(320, 240), ctx=gl, camera=cam, samples=0, shadow_size=256)
    img = _bare(Renderer(scene, **kw), 0.0).astype(float) @ LUM
    old = _bare(Renderer(scene, look=Look.classic(), **kw), 0.0).astype(float) @ LUM

    def detail(a, rows):  # mean absolute difference between neighbouring pixels
        return np.abs(np.diff(a[rows], axis=1)).mean()
    near = slice(200, 240)
    assert detail(img, near) > 3 * detail(old, near)
    assert detail(img, near) > 2.0
    horizon = int(np.argmax(np.abs(np.diff(img.mean(1))) > 0.5))  # first step down the sky
    dirs = _pixel_dirs(cam, (320, 240))
    row_h = int(np.argmax(dirs[:, 160, 1] < 0))  # the first row below the horizon
    band = slice(row_h + 1, row_h + 6)
    assert detail(img, band) < 0.35 * detail(img, near)
    # Haze: just under the horizon the ground is close to the sky just above it.
    assert abs(img[row_h + 1].mean() - img[row_h - 2].mean()) < 25
    assert horizon >= 0


def test_bad_look_styles_and_exposures_fail():
    assert Look.classic().style == "classic" and Look().style == "filmic"
    with pytest.raises(RenderError) as e:
        Look(style="noir")
    assert e.value.param == "look.style"
    with pytest.raises(RenderError) as e:
        Look(exposure=0.0)
    assert e.value.param == "look.exposure"


# ------------------------------------------------------------------ levels of detail
LOD_CAM = Camera(eye=(0.5, 1.5, 3.0), target=(0.0, 1.5, -1.0), fov=40)
LOD_SIZE = (240, 180)


@pytest.fixture(scope="module")
def lod_scene(scene):
    return scene.with_(layout={"kind": "canopy", "count": 150})


def _projected(sc) -> np.ndarray:
    """Each lamina's projected length at rest by the test's own pinhole: lamina length x
    scale / distance x focal length in pixels."""
    pos = sc.layout.leaf_rest[:, :3, 3]
    dist = np.linalg.norm(pos - np.asarray(LOD_CAM.eye), axis=1)
    focal = LOD_SIZE[1] / (2 * math.tan(math.radians(LOD_CAM.fov) / 2))
    return focal * sc.leaf_spec.lamina_length * np.asarray(sc.leaf_scale) / dist


def _thresholds(sc) -> tuple[float, float]:
    """Card and middle thresholds that split this view's leaves in three parts."""
    px = _projected(sc)
    return float(np.quantile(px, 0.3)), float(np.quantile(px, 0.7))


def test_lod_levels_follow_the_projected_size(gl, lod_scene):
    sc = lod_scene
    card, mid = _thresholds(sc)
    kw = dict(size=LOD_SIZE, ctx=gl, camera=LOD_CAM, samples=0, shadow_size=64)
    r = Renderer(sc, lod_pixels=card, mid_pixels=mid, **kw)
    px, lev = r.leaf_pixels, r.lod_levels
    assert np.allclose(px, _projected(sc))
    assert np.array_equal(lev == 0, px >= mid)
    assert np.array_equal(lev == 1, (px >= card) & (px < mid))
    assert np.array_equal(lev == 2, px < card)
    counts = np.bincount(lev, minlength=3)
    assert counts.min() > 0, counts
    st = r.stats
    assert (st.full_leaves, st.mid_leaves, st.lod_leaves) == tuple(counts)
    m = r._meshes
    assert m["mid"].triangles <= 16 < m["lamina"].triangles and m["lod"].triangles == 4
    assert r.triangles_per_frame == (
        counts[0] * (m["lamina"].triangles + m["petiole"].triangles)
        + counts[1] * (m["mid"].triangles + m["mid_petiole"].triangles)
        + counts[2] * 4 + len(sc.rig.branches) * m["tube"].triangles)
    # Without the middle level, its leaves go full: more triangles.
    no_mid = Renderer(sc, lod_pixels=card, mid_pixels=0.0, **kw)
    assert no_mid.stats.mid_leaves == 0 and no_mid.stats.full_leaves == counts[:2].sum()
    assert no_mid.triangles_per_frame > r.triangles_per_frame
    r.release()
    no_mid.release()


def _three_level_renderer(gl, sc, motion: str) -> Renderer:
    card, mid = _thresholds(sc)
    return Renderer(sc, motion=motion, size=LOD_SIZE, ctx=gl, camera=LOD_CAM, samples=0,
                    shadow_size=512, lod_pixels=card, mid_pixels=mid)


def _lamina_draws(r: Renderer) -> list[int]:
    return [n for part, _, _, n, tag in r._vaos if part == "lamina" and tag == "main"]


def test_a_frame_with_all_three_levels(gl, lod_scene):
    g = _three_level_renderer(gl, lod_scene, "gpu")
    assert g.motion_used == "gpu" and min(np.bincount(g.lod_levels, minlength=3)) > 0
    a = g.render(1.3).astype(int)
    # One instanced lamina draw per level (full, middle, card), each of its leaves.
    assert _lamina_draws(g) == np.bincount(g.lod_levels, minlength=3).tolist()
    assert (np.abs(a - _bare(g, 1.3).astype(int)).sum(-1) > 30).sum() > 100
    # The middle leaves' petioles come from the pose pass too; the cards have none.
    m = g.gpu_matrices(1.3)
    assert not np.isnan(m["petiole"][g.lod_levels == 1]).any()
    assert np.isnan(m["petiole"][g.lod_levels == 2]).all()
    g.release()


@pytest.mark.slow
def test_three_levels_render_alike_on_gpu_and_cpu(gl, lod_scene):
    g = _three_level_renderer(gl, lod_scene, "gpu")
    c = _three_level_renderer(gl, lod_scene, "cpu")
    assert _lamina_draws(c) == _lamina_draws(g)
    a, b = g.render(1.3), c.render(1.3)
    assert np.abs(a.astype(int) - b.astype(int)).mean() < 0.5
    g.release()
    c.release()
