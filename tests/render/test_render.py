"""Renderer: golden images, where the frames change, the leaf's hue, the shadow, parity."""

from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from leafwind.errors import MotionWarning
from leafwind.render import Camera, Renderer

GOLDEN = Path(__file__).parent / "golden"
SIZE = (160, 120)
TIMES = (0.0, 2.5, 7.0)
# Mean absolute difference allowed (0-255): drivers round differently, not by much.
TOLERANCE = 2.0
# ... and the share of pixels allowed to differ visibly (sum over RGB > 24): a leaf that
# moved changes a few percent of the frame while the mean stays small.
MOVED_SHARE = 0.005


@pytest.fixture(scope="module")
def cpu(gl, scene):
    return Renderer(scene, size=SIZE, motion="cpu", samples=4, shadow_size=1024, ctx=gl)


@pytest.fixture(scope="module")
def gpu(gl, scene):
    return Renderer(scene, size=SIZE, motion="gpu", samples=4, shadow_size=1024, ctx=gl)


def _leaf_mask(r: Renderer, t: float, *, shadows: bool = True) -> np.ndarray:
    """Pixels where the plant (leaf, petiole, twig) or, if ``shadows``, its shadow is:
    those that differ from the bare sky and ground."""
    saved_vaos, saved_sh = r._vaos, r.shadows
    r.shadows = saved_sh and shadows
    try:
        img = r.render(t).astype(int)
        r._vaos = []
        bare = r.render(t).astype(int)
    finally:
        r._vaos, r.shadows = saved_vaos, saved_sh
    # Rendering is deterministic, so any difference is the plant's: a low threshold keeps a
    # leaf that happens to be as bright as the ground behind it.
    return np.abs(img - bare).sum(-1) > 6


@pytest.mark.parametrize("t", TIMES)
def test_golden(cpu, regen, tmp_path, t):
    img = cpu.render(t)
    path = GOLDEN / f"default_t{t:04.1f}.png"
    if regen or not path.exists():
        path.parent.mkdir(exist_ok=True)
        Image.fromarray(img).save(path)
        pytest.skip(f"wrote {path}")
    ref = np.asarray(Image.open(path).convert("RGB")).astype(int)
    diff = np.abs(img.astype(int) - ref)
    moved = float((diff.sum(-1) > 24).mean())
    if diff.mean() > TOLERANCE or moved > MOVED_SHARE:
        out = Path("tests-output") / f"diff_{path.stem}.png"
        out.parent.mkdir(exist_ok=True)
        Image.fromarray(np.clip(diff * 4, 0, 255).astype(np.uint8)).save(out)
        Image.fromarray(img).save(out.with_name(f"got_{path.stem}.png"))
        pytest.fail(f"{path.name}: mean difference {diff.mean():.2f} (allowed {TOLERANCE}), "
                    f"{100 * moved:.2f} % of pixels differ visibly (allowed "
                    f"{100 * MOVED_SHARE:.1f} %); diff image in {out}")


def test_gpu_matches_cpu_image(cpu, gpu):
    a = cpu.render(2.5).astype(int)
    b = gpu.render(2.5).astype(int)
    assert np.abs(a - b).mean() < 0.5


def test_frames_change_only_where_the_leaf_and_its_shadow_are(cpu):
    a = cpu.render(0.0).astype(int)
    b = cpu.render(1.5).astype(int)
    changed = np.abs(a - b).sum(-1) > 24
    assert changed.sum() > 20
    leaf = _leaf_mask(cpu, 0.0) | _leaf_mask(cpu, 1.5)
    # The union of the leaf's (and its shadow's) two silhouettes, grown by two pixels.
    grown = leaf.copy()
    for ax in (0, 1):
        for s in (-2, -1, 1, 2):
            grown |= np.roll(leaf, s, axis=ax)
    outside = changed & ~grown
    assert outside.sum() == 0
    assert changed.sum() < 0.25 * changed.size


def test_leaf_pixels_are_green(cpu):
    img = cpu.render(2.5)
    mask = _leaf_mask(cpu, 2.5, shadows=False)
    assert mask.sum() > 30
    hues = np.array([colorsys.rgb_to_hsv(*(img[y, x] / 255.0))[0]
                     for y, x in zip(*np.nonzero(mask), strict=True)])
    green = (hues > 60 / 360) & (hues < 170 / 360)
    assert green.mean() > 0.8


def test_shadow_falls_on_the_ground(gl, scene):
    # Look straight down on the leaf: the only thing a shadow can darken is the ground.
    cam = Camera(eye=(0.08, 0.9, 0.02), target=(0.08, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=30)
    on = Renderer(scene, size=SIZE, ctx=gl, camera=cam, samples=0, shadow_size=1024)
    off = Renderer(scene, size=SIZE, ctx=gl, camera=cam, samples=0, shadow_size=1024,
                   shadows=False)
    a = on.render(1.0).astype(int).sum(-1)
    b = off.render(1.0).astype(int).sum(-1)
    darker = (b - a) > 20
    leaf = _leaf_mask(on, 1.0, shadows=False)
    assert (darker & ~leaf).sum() > 50, "no shadow on the ground"
    assert (a <= b + 3).all(), "a shadow never brightens"


# Paths of 6 s: the 10-s default clip runs past their ends into the mirror (it warns).
_ANCHORED = {ax: {"anchored": True, "period": 6.0} for ax in "xyr"}


@pytest.mark.parametrize("layout,motion,wind", [
    (None, None, None), ({"kind": "canopy", "count": 200}, None, None),
    (None, _ANCHORED, None),  # the mirrored path's table read past its first period
    # A fine gust field: leaves and twigs between many lattice nodes.
    ({"kind": "canopy", "count": 200}, None, {"gust_length": 0.3, "gustiness": 0.8}),
])
def test_gpu_poses_match_cpu(gl, scene, layout, motion, wind):
    sc = scene if layout is None else scene.with_(layout=layout)
    sc = sc if motion is None else sc.with_(motion=motion)
    sc = sc if wind is None else sc.with_(wind=wind)
    if wind is not None:
        lattice = sc.rig.leaves.drives[0].gust_lattice
        assert len(lattice) > 3 and len(sc.rig.branches.drives[0].gust_lattice) > 3
    if motion is not None:
        with pytest.warns(MotionWarning, match="plays the path backwards"):
            sc.rig  # noqa: B018 - built once here, where its warning is expected
    r = Renderer(sc, size=(32, 32), motion="gpu", ctx=gl, samples=0, shadow_size=256)
    assert r.motion == "gpu"
    s = np.asarray(sc.leaf_scale)
    from leafwind.motion import mat_petiole_straight

    for t in (0.0, 3.3, 9.97):
        got = r.gpu_lamina_matrices(t)
        p = sc.rig.poses(np.array([t]))
        ref = p.world[:, 0].copy()
        ref[:, :3, :3] *= s[:, None, None]
        assert np.abs(got - ref).max() < 1e-4
        # The petioles and the twigs the pose pass writes for the draws, too.
        m = r.gpu_matrices(t)
        sm = np.zeros((len(s), 4, 4))
        sm[:, 0, 0] = sm[:, 1, 1] = sm[:, 2, 2] = s
        sm[:, 3, 3] = 1.0
        local = p.local[:, 0].copy()
        local[:, :3, 3] /= s[:, None]
        pet = p.base[:, 0] @ mat_petiole_straight(local, sc.leaf_spec.petiole_length) @ sm
        drawn = ~np.isnan(m["petiole"][:, 0, 0])  # near leaves (all of the single leaf;
        assert drawn.any() == (layout is None)     # none of the canopy's at 32 x 32)
        assert np.abs(m["petiole"][drawn] - pet[drawn]).max(initial=0.0) < 1e-4
        twig = ~np.isnan(m["branch"][:, 0, 0])
        assert twig.any()
        assert np.abs(m["branch"][twig] - p.branch[twig, 0]).max() < 1e-4


def test_lod_uses_cheap_lamina_far_away(gl, scene):
    sc = scene.with_(layout={"kind": "canopy", "count": 300})
    r = Renderer(sc, size=(64, 48), ctx=gl, samples=0, shadow_size=256)
    assert r.stats.lod_leaves > 0
    near = Renderer(sc, size=(64, 48), ctx=gl, samples=0, shadow_size=256, lod_pixels=0)
    assert near.triangles_per_frame > r.triangles_per_frame


def test_lamina_texture_is_the_geometry_modules(cpu, scene):
    from leafwind.geometry import TextureFrame
    from leafwind.geometry.texture import leaf_texture

    frame = TextureFrame.around(scene.leaf_spec.outline)
    for tex, side in ((cpu._texture, "upper"), (cpu._texture_lower, "lower")):
        ref = leaf_texture(scene.leaf_spec.outline, side=side, resolution=512, frame=frame,
                           rng=scene.config.seed)
        got = np.frombuffer(tex.read(), dtype=np.uint8).reshape(ref.shape)
        assert np.array_equal(got, ref)


def test_back_faces_show_the_paler_lower_side(gl, scene):
    # From below, the lamina's back faces: drawn from the lower side's texture, they are
    # lighter than the same faces drawn from the upper side's.
    cam = Camera(eye=(0.08, -0.5, 0.25), target=(0.08, 0.0, 0.0), fov=30)
    r = Renderer(scene, size=SIZE, ctx=gl, camera=cam, samples=0, shadows=False,
                 shadow_size=256)
    two = r.render(1.0).astype(float)
    lower, r._texture_lower = r._texture_lower, None  # one image: the shader's paling
    try:
        one = r.render(1.0).astype(float)
    finally:
        r._texture_lower = lower
    leaf = _leaf_mask(r, 1.0, shadows=False)
    assert leaf.sum() > 30
    lum = [0.2126, 0.7152, 0.0722]
    assert (two[leaf] @ lum).mean() > (one[leaf] @ lum).mean() + 2


def _nested_rig_scene(scene):
    """A canopy whose first leaf hangs on a structural branch that bears twigs: a rig the
    vertex shader cannot pose (a leaf-bearing branch with a leaf-bearing parent)."""
    from leafwind.motion import Rig

    sc = scene.with_(layout={"kind": "canopy", "count": 12})
    rig = sc.rig
    bi = rig.branch_index.copy()
    bi[0] = int(rig.branches.parent[bi[0]])
    sc.__dict__["rig"] = Rig(rig.branches, rig.leaves, bi, rig.attachment)
    return sc


def test_motion_used_says_where_the_motion_ran(gl, scene):
    kw = dict(size=(32, 32), ctx=gl, samples=0, shadow_size=256)
    gpu = Renderer(scene, motion="gpu", **kw)
    assert (gpu.motion_used, gpu.motion_fallback) == ("gpu", None)
    cpu = Renderer(scene, motion="cpu", **kw)
    assert (cpu.motion_used, cpu.motion_fallback) == ("cpu", None)  # asked for: no fallback
    nested = _nested_rig_scene(scene)
    fb = Renderer(nested, motion="gpu", **kw)
    assert fb.motion_used == "cpu"
    assert "hangs on leaf-bearing branch" in fb.motion_fallback
    assert fb.render(1.0).std() > 0
    # A live update follows the new rig, both ways.
    gpu.update_scene(nested)
    assert gpu.motion_used == "cpu" and gpu.motion_fallback == fb.motion_fallback
    gpu.update_scene(scene)
    assert (gpu.motion_used, gpu.motion_fallback) == ("gpu", None)


def _penumbra_ratio(gl, scene, softness: float, drop: float) -> float:
    """Penumbra / umbra pixels of the leaf's shadow on the ground, seen from above."""
    from leafwind.render.renderer import Look

    cam = Camera(eye=(0.08, 0.9, 0.02), target=(0.08, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=30)
    look = Look(shadow_softness=softness, ground_drop=drop)
    kw = dict(size=SIZE, ctx=gl, camera=cam, samples=0, shadow_size=1024, look=look)
    a = Renderer(scene, **kw).render(1.0).astype(float).sum(-1)
    b = Renderer(scene, shadows=False, **kw).render(1.0).astype(float).sum(-1)
    dark = (b - a) / np.maximum(b, 1)
    full = dark.max()
    penumbra = ((dark > 0.1 * full) & (dark < 0.8 * full)).sum()
    return penumbra / max(int((dark >= 0.8 * full).sum()), 1)


def test_shadow_penumbra_widens_with_distance_from_the_occluder(gl, scene):
    near, far = (_penumbra_ratio(gl, scene, 0.03, d) for d in (0.0, 1.2))
    assert far > 2.0 * near
    # A fixed-width filter barely changes (the shadow's size on screen does, a little).
    fixed_near, fixed_far = (_penumbra_ratio(gl, scene, 0.0, d) for d in (0.0, 1.2))
    assert far / near > 1.5 * fixed_far / fixed_near


def test_gpu_poses_beyond_one_texture_row_of_twigs(gl, scene):
    # More twigs than a texture side holds (16384 on llvmpipe): the twig texture wraps
    # them over several columns; every leaf must still find its own twig.
    sc = scene.with_(layout={"kind": "canopy", "count": 33_000, "pairs": 1})
    r = Renderer(sc, size=(32, 32), motion="gpu", ctx=gl, samples=0, shadow_size=256)
    assert r.motion == "gpu" and r._twig_idx.size > 16_384 and r._twigs_per_row >= 2
    s = np.asarray(sc.leaf_scale)
    t = 4.2
    got = r.gpu_lamina_matrices(t)
    ref = sc.rig.poses(np.array([t])).world[:, 0].copy()
    ref[:, :3, :3] *= s[:, None, None]
    assert np.abs(got - ref).max() < 1e-4


def test_release_frees_the_gl_objects_on_a_shared_context(gl, scene):
    sc = scene.with_(layout={"kind": "canopy", "count": 50})
    for motion in ("gpu", "cpu"):
        r = Renderer(sc, size=(64, 48), ctx=gl, samples=4, shadow_size=256, motion=motion)
        r.render(0.5)
        objs = [m.vbo for m in r._meshes.values()] + [r._texture, r._fbo, r._shadow_tex]
        objs += [vao for _, vao, *_ in r._vaos] + list(r._dyn.values())
        objs += list(r._pose_out.values())
        if motion == "gpu":
            objs.append(r._noise_tex)
        r.release()
        r.release()  # a second call does nothing
        assert all(type(o.mglo).__name__ == "InvalidObject" for o in objs)
    # The shared context is still usable.
    assert Renderer(scene, size=(32, 24), ctx=gl, samples=0, shadow_size=256).render(0.0).shape \
        == (24, 32, 3)


def test_gpu_matrices_when_the_twigs_do_not_fill_the_last_texture_row(gl, scene, monkeypatch):
    # A small texture limit wraps a small canopy's twigs as 16384 does a big one's: with a
    # twig count that is not a multiple of the twigs per row, the pose buffer has padding
    # slots after the last twig, which are no branch's.
    monkeypatch.setattr(gl, "_info", {**gl.info, "GL_MAX_TEXTURE_SIZE": 16})
    sc = scene.with_(layout={"kind": "canopy", "count": 100})
    r = Renderer(sc, size=(32, 32), motion="gpu", ctx=gl, samples=0, shadow_size=256)
    try:
        nt, per_row = r._twig_idx.size, r._twigs_per_row
        assert per_row >= 2 and nt % per_row, (nt, per_row)
        t = 2.7
        m = r.gpu_matrices(t)
        p = sc.rig.poses(np.array([t]))
        twig = ~np.isnan(m["branch"][:, 0, 0])
        assert twig.sum() == nt
        assert np.abs(m["branch"][twig] - p.branch[twig, 0]).max() < 1e-4
        ref = p.world[:, 0].copy()
        ref[:, :3, :3] *= np.asarray(sc.leaf_scale)[:, None, None]
        assert np.abs(m["lamina"] - ref).max() < 1e-4
    finally:
        r.release()


@pytest.mark.parametrize("motion", ["gpu", "cpu"])
@pytest.mark.parametrize("lod_pixels", [14.0, 0.0])
def test_update_scene_frees_what_the_previous_scene_made(gl, scene, motion, lod_pixels):
    # The interactive viewer calls update_scene on every parameter change: whatever one
    # scene's setup made on the GPU must be gone once the next scene replaces it.
    sc = scene.with_(layout={"kind": "canopy", "count": 50})
    r = Renderer(sc, size=(32, 32), motion=motion, ctx=gl, samples=0, shadow_size=256,
                 lod_pixels=lod_pixels)
    made: list = []
    kinds = ("buffer", "texture", "vertex_array")
    try:
        for name in kinds:
            def record(*a, _make=getattr(type(gl), name), **k):
                obj = _make(gl, *a, **k)
                made.append(obj)
                return obj
            setattr(gl, name, record)
        r.update_scene(sc.with_(layout={"kind": "canopy", "count": 60}))
        r.render(0.3)
        first = list(made)
        r.update_scene(sc)
        alive = [o for o in first if type(o.mglo).__name__ != "InvalidObject"]
    finally:
        for name in kinds:
            gl.__dict__.pop(name, None)
        r.release()
    assert first
    assert not alive, f"{len(alive)} of {len(first)} GL objects outlived their scene"


def test_fade_never_reaches_back_past_a_cpu_motion_scene(gl, scene):
    # GPU scene -> a rig only the CPU can pose -> GPU scene, with fade: the middle scene
    # has no noise tables to fade from, so the last change is a cut, not a fade from the
    # first scene's tables (which must be gone).
    r = Renderer(scene, motion="gpu", size=(32, 32), ctx=gl, samples=0, shadow_size=256)
    first = (r._noise_tex, r._chan_tex)
    r.update_scene(_nested_rig_scene(scene), fade=True)
    assert r.motion_used == "cpu" and r.prev_weight == 0.0
    assert all(type(t.mglo).__name__ == "InvalidObject" for t in first)
    r.update_scene(scene, fade=True)
    assert r.motion_used == "gpu" and r.prev_weight == 0.0 and r._prev_tex is None
    r.release()


@pytest.mark.parametrize(("driver", "samples", "want"), [
    ("llvmpipe (LLVM 15.0.6, 256 bits)", 4, 1.0),
    ("llvmpipe (LLVM 15.0.6, 256 bits)", 0, 8.0),
    ("softpipe", 8, 1.0),
    ("Software Rasterizer", 4, 1.0),
    ("NVIDIA H100 80GB HBM3/PCIe/SSE2", 4, 8.0),
    ("AMD Radeon RX 7900 XTX (radeonsi, navi31, LLVM 17.0.6, DRM 3.54)", 4, 8.0),
])
def test_leaf_anisotropy_is_off_only_with_msaa_on_software(driver, samples, want):
    from leafwind.render.renderer import leaf_anisotropy

    assert leaf_anisotropy(driver, samples) == want


def test_leaf_textures_use_the_renderers_anisotropy(gl, scene):
    from leafwind.render.context import renderer_name
    from leafwind.render.renderer import leaf_anisotropy

    seen = set()
    for samples in (0, 4):
        r = Renderer(scene, size=(32, 24), ctx=gl, samples=samples, shadow_size=256)
        assert r.anisotropy == leaf_anisotropy(renderer_name(gl), r.samples)
        for tex in (r._texture, r._texture_lower):
            if tex is not None:
                assert tex.anisotropy == pytest.approx(r.anisotropy)
        seen.add(r.anisotropy)
        r.release()
    if "llvmpipe" in renderer_name(gl).lower():  # CI: both settings were exercised
        assert seen == {1.0, 8.0}
