"""Flutter and bend: on top of eqs. (9)-(13), never instead of them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from leafwind.errors import ConfigError, MotionError
from leafwind.motion import FlutterParams, bend_lamina, mat_flutter, mat_leaf_local
from leafwind.motion.flutter import build_flutter, flutter_factor, reconfiguration
from leafwind.motion.leaf import ChannelDrive
from leafwind.scene import Scene, poses_arrays

FPS = 60.0
RIGID = {"flutter": 0.0, "bend": 0.0}


def _canopy(preset: str = "gentle-breeze", seed: int = 4, **motion) -> Scene:
    return Scene.default().with_(layout={"kind": "canopy", "count": 24},
                                 wind={"preset": preset}, seed=seed, motion=motion)


def _band_power(world: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Welch power of the lamina's rotation (its X and normal axes' direction cosines,
    from ``world``) between ``lo`` and ``hi`` Hz, per leaf."""
    r = world[:, :, :3, :3]
    sig = np.concatenate([r[..., :, 0], r[..., :, 1]], -1)
    f, p = welch(sig, fs=FPS, nperseg=256, axis=1)
    return p.sum(-1)[:, (f >= lo) & (f <= hi)].sum(1)


def test_flutter_raises_the_2_8_hz_power_of_the_rotation_and_is_gone_when_off():
    t = np.arange(0.0, 12.0, 1.0 / FPS)
    ratios = {}
    for preset in ("light-air", "gale"):
        r = []
        for seed in (4, 9):
            on = _canopy(preset, seed).poses(t).world
            off = _canopy(preset, seed, **RIGID).poses(t).world
            r.append(_band_power(on, 2.0, 8.0) / _band_power(off, 2.0, 8.0))
        ratios[preset] = np.concatenate(r)
    # docs/method.md: about 8x in light air, 6x in a gale (48 leaves each here).
    assert np.median(ratios["light-air"]) > 4.0 and ratios["light-air"].min() > 1.5
    assert np.median(ratios["gale"]) > 3.0 and ratios["gale"].min() > 1.5
    # Flutter dominates at low wind; the branches' buffeting takes over at high wind.
    assert np.median(ratios["light-air"]) > np.median(ratios["gale"])


def test_off_is_todays_rigid_motion_bit_for_bit():
    from leafwind.motion import build_rig

    sc = _canopy(**RIGID)
    assert sc.rig.flutter is None
    c = sc.config
    rig = build_rig(sc.layout, sc.motion_params, sc.wind, rng=c.seed,
                    variation=c.layout.variation)
    t = np.arange(30) / 30.0
    for jit in (None, False):
        a, b = sc.rig.poses(t, jit=jit), rig.poses(t, jit=jit)
        for k in ("world", "local", "base", "noise", "angles", "displacement"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), k
        assert a.flutter is None and a.bend is None
    arrays = poses_arrays(sc, t)
    assert not arrays["flutter"].any() and not arrays["bend"].any()
    # Either part alone keeps the rig's flutter set.
    assert _canopy(flutter=0.0).rig.flutter is not None
    assert _canopy(bend=0.0).rig.flutter is not None


def test_the_paper_identities_hold_with_flutter_and_bend_on():
    sc = _canopy("fresh-breeze")
    lv, fs = sc.rig.leaves, sc.rig.flutter
    t = np.arange(45) / 30.0
    for jit in (None, False):
        p = sc.rig.poses(t, jit=jit)
        n = p.noise
        np.testing.assert_allclose(p.angles[..., 0], lv.wx[:, None] * n[:, 0], atol=1e-15)
        np.testing.assert_allclose(p.angles[..., 1], lv.wy[:, None] * n[:, 1], atol=1e-15)
        np.testing.assert_allclose(p.angles[..., 2], lv.wr[:, None] * n[:, 2]
                                   + lv.a[:, None] * p.angles[..., 0], atol=1e-15)
        np.testing.assert_allclose(p.displacement[..., 0], lv.dx[:, None] * n[:, 0], atol=1e-15)
        np.testing.assert_allclose(p.displacement[..., 1], lv.dy[:, None] * n[:, 1], atol=1e-15)
        np.testing.assert_allclose(p.local, mat_leaf_local(p.angles, p.displacement),
                                   atol=1e-14)
        assert np.all(np.abs(n) <= 1.0)
        # The local motion is that of the rigid rig, exactly the same leaves.
        rigid = sc.rig.without_flutter().poses(t, jit=jit)
        np.testing.assert_allclose(p.local, rigid.local, atol=1e-15)
        # world = base · local · F, F about the lamina's base: the base stays put, so the
        # straight petiole (drawn from local) still meets the blade.
        np.testing.assert_allclose(p.world, p.base @ p.local @ fs.mats(p.flutter), atol=1e-14)
        pivot = np.zeros((len(fs), 1, 4))
        pivot[:, 0, 2] = fs.pivot
        pivot[..., 3] = 1.0
        a = np.einsum("ltij,lj->lti", p.world, pivot[:, 0])
        b = np.einsum("ltij,lj->lti", rigid.world, pivot[:, 0])
        np.testing.assert_allclose(a, b, atol=1e-14)
        assert np.abs(p.world - rigid.world).max() > 1e-3   # and the blade did move
        r = p.world[..., :3, :3]
        np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3),
                                   r.shape), atol=1e-13)


def test_compiled_and_numpy_paths_agree_including_float32_blocks():
    sc = _canopy("strong-breeze")
    t = np.arange(50) / 24.0
    a, b = sc.rig.poses(t), sc.rig.poses(t, jit=False)
    for k in ("world", "local", "base", "flutter", "bend", "noise"):
        np.testing.assert_allclose(getattr(a, k), getattr(b, k), atol=1e-12, rtol=0, err_msg=k)
    np.testing.assert_allclose(sc.rig.world(t), b.world, atol=1e-12, rtol=0)
    f32 = poses_arrays(sc, t, dtype="float32")
    for k in ("world", "flutter", "bend"):
        ref = getattr(b, k)
        assert f32[k].dtype == np.float32
        assert np.all(np.abs(f32[k] - ref) <= 2.0 ** -24 * np.abs(ref) + 1e-15), k


def test_bounds_of_the_flutter_angles_and_bend_parameters():
    t = np.arange(0.0, 20.0, 1.0 / 30.0)
    for preset in ("light-breeze", "gale"):
        sc = _canopy(preset)
        fs = sc.rig.flutter
        fl, bd = fs.evaluate(t)
        assert np.all(np.abs(fl[..., 0]) <= fs.pitch[:, None])
        assert np.all(np.abs(fl[..., 1]) <= fs.twist[:, None])
        assert np.all(np.abs(bd[..., 0]) <= fs.bend[:, None])
        assert np.all((bd[..., 1] >= 0) & (bd[..., 1] <= fs.curl[:, None]))
        assert np.all(fs.pitch <= np.pi / 4) and np.all(fs.curl <= np.pi)
        # The amplitudes are reached to within a factor: the bounds are not loose.
        assert np.abs(fl[..., 0]).max() > 0.3 * fs.pitch.max()


def test_amplitudes_follow_the_wind_as_documented():
    assert flutter_factor(0.0) == 0.0
    assert flutter_factor(4.5) == pytest.approx(1.0)
    speeds = np.linspace(0.0, 25.0, 51)
    phi = np.array([flutter_factor(v) for v in speeds])
    assert np.all(np.diff(phi) > 0)
    assert flutter_factor(0.5) < 0.15 and flutter_factor(2.5) > 0.75    # onset
    assert flutter_factor(19.0) < 1.5                                    # weak growth
    r = np.array([reconfiguration(v) for v in speeds])
    assert r[0] == 0.0 and np.all(np.diff(r) > 0) and r[-1] < 1.0
    assert reconfiguration(10.0) == pytest.approx(0.5)
    calm = _canopy("calm").rig.flutter
    gale = _canopy("gale").rig.flutter
    assert calm.pitch.max() < 0.05 * gale.pitch.min()
    assert gale.curl.min() > 3 * _canopy("gentle-breeze").rig.flutter.curl.max()


def test_same_seed_same_bytes_neighbours_differ():
    t = np.arange(90) / 30.0
    a = _canopy(seed=7).poses(t)
    b = _canopy(seed=7).poses(t)
    c = _canopy(seed=8).poses(t)
    for k in ("world", "flutter", "bend"):
        assert getattr(a, k).tobytes() == getattr(b, k).tobytes()
    assert not np.array_equal(a.flutter, c.flutter)
    fl = a.flutter[..., 0]
    corr = np.corrcoef(fl)[np.triu_indices(len(fl), 1)]
    assert np.median(np.abs(corr)) < 0.3   # leaves side by side flutter on their own


def test_bend_lamina_is_bounded_isometric_and_the_identity_at_rest():
    from leafwind.geometry import default_leaf, lamina_mesh

    spec = default_leaf()
    m = lamina_mesh(spec.outline, petiole_length=spec.petiole_length, detail=8,
                    sides="upper")
    base, length = spec.petiole_length, spec.lamina_length
    width = float(np.abs(spec.outline[:, 0]).max())
    kw = {"base": base, "length": length, "width": width}
    np.testing.assert_allclose(bend_lamina(m.positions, np.zeros(2), **kw), m.positions,
                               atol=1e-15)
    rng = np.random.default_rng(0)
    params = np.column_stack([rng.uniform(-0.8, 0.8, 64), rng.uniform(0.0, 3.0, 64)])
    out, nrm = bend_lamina(m.positions, params, normals=m.normals, **kw)
    assert out.shape == (64, len(m.positions), 3)
    disp = np.linalg.norm(out - m.positions, axis=-1)
    bound = (np.abs(params[:, :1]) * (length + width) + params[:, 1:] * width)
    assert np.all(disp <= bound + 1e-12)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1),
                               np.broadcast_to(np.linalg.norm(m.normals, axis=-1), disp.shape),
                               atol=1e-6)
    # Isometric: the midrib keeps its length, a cross-section its width.
    z = np.linspace(base, base + length, 400)
    rib = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    bent = bend_lamina(rib, params, **kw)
    seg = np.linalg.norm(np.diff(bent, axis=1), axis=-1).sum(-1)
    np.testing.assert_allclose(seg, length, rtol=1e-5)
    x = np.linspace(-width, width, 401)
    sec = np.column_stack([x, np.zeros_like(x), np.full_like(x, base + 0.5 * length)])
    bent = bend_lamina(sec, params, **kw)
    np.testing.assert_allclose(np.linalg.norm(np.diff(bent, axis=1), axis=-1).sum(-1),
                               2 * width, rtol=1e-5)
    # Positive bend turns the tip towards +Y, positive curl lifts the margins to +Y.
    tip = bend_lamina(rib[-1:], np.array([0.5, 0.0]), **kw)[0]
    assert tip[1] > 0 and tip[2] < base + length
    edge = bend_lamina(sec[[0, -1]], np.array([0.0, 1.0]), **kw)
    assert np.all(edge[:, 1] > 0) and np.all(np.abs(edge[:, 0]) < width)
    # The surface normal is the deformed surface's: checked against a finite difference.
    eps = 1e-6
    p0 = np.array([[0.01, 0.0, base + 0.04]])
    ex, ez = np.array([eps, 0.0, 0.0]), np.array([0.0, 0.0, eps])
    dx = bend_lamina(p0 + ex, params[:1], **kw) - bend_lamina(p0 - ex, params[:1], **kw)
    dz = bend_lamina(p0 + ez, params[:1], **kw) - bend_lamina(p0 - ez, params[:1], **kw)
    fd = np.cross(dz[0, 0], dx[0, 0])
    fd /= np.linalg.norm(fd)
    _, n = bend_lamina(p0, params[:1], normals=np.array([[0.0, 1.0, 0.0]]), **kw)
    np.testing.assert_allclose(n[0, 0], fd, atol=1e-6)


def test_mat_flutter_pivots_about_the_lamina_base():
    ang = np.array([[0.3, -0.2], [0.0, 0.0]])
    f = mat_flutter(ang, 0.05)
    np.testing.assert_allclose(f[1], np.eye(4), atol=0)
    np.testing.assert_allclose(f[0] @ [0, 0, 0.05, 1], [0, 0, 0.05, 1], atol=1e-15)
    # Positive pitch moves the tip towards −Y, as θX does (docs/poses.md).
    assert (f[0] @ [0, 0, 0.15, 1])[1] < 0


@pytest.mark.parametrize("key,value", [("flutter", -1.0), ("bend", -0.5), ("flutter", 9.0),
                                       ("flutter_pitch", 2.0), ("curl_angle", -1.0)])
def test_bad_config_names_the_key(key, value):
    with pytest.raises(ConfigError, match=f"motion.{key}"):
        Scene.default().with_(motion={key: value})


def test_bad_api_input_raises_motion_errors():
    with pytest.raises(MotionError, match="flutter"):
        FlutterParams(flutter=-1.0)
    with pytest.raises(MotionError, match="step"):
        FlutterParams(step=0.0)
    with pytest.raises(MotionError, match="params"):
        bend_lamina(np.zeros((3, 3)), np.zeros(3), base=0.0, length=1.0, width=1.0)
    with pytest.raises(MotionError, match="width"):
        bend_lamina(np.zeros((3, 3)), np.zeros(2), base=0.0, length=1.0, width=0.0)
    fs = build_flutter(3, FlutterParams(), speed=4.5, pivot=0.03)
    from leafwind.motion import Rig

    rig = _canopy().rig
    with pytest.raises(MotionError, match="flutter"):
        Rig(rig.branches, rig.leaves, rig.branch_index, rig.attachment, fs)
    assert build_flutter(3, FlutterParams(flutter=0.0, bend=0.0), speed=4.5,
                         pivot=0.03) is None
    assert isinstance(fs.drives[0], ChannelDrive)
