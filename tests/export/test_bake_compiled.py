"""The exporters' motion from the compiled kernels equals the numpy reference path."""

import numpy as np
import pytest

from leafwind.export._bake import _bake_leaves, leaf_tracks
from leafwind.motion._kernels import get_kernels
from leafwind.scene import load_scene

needs_jit = pytest.mark.skipif(get_kernels() is None, reason="numba unavailable or disabled")


def _scene(name):
    sc = load_scene()
    return {"default": sc, "twig": sc.with_(layout={"kind": "twig", "pairs": 3}),
            "canopy": sc.with_(layout={"kind": "canopy", "count": 200}, wind={"sync": 0.3}),
            "anchored": sc.with_(layout={"kind": "canopy", "count": 200},
                                 motion={"x": {"anchored": True, "period": 16.0}}),
            "tree": sc.with_(layout={"kind": "tree", "count": 60}, wind={"preset": "gale"})
            }[name]


@needs_jit
@pytest.mark.parametrize("name", ["default", "twig", "tree", "canopy", "anchored"])
@pytest.mark.parametrize("loop", [False, True])
def test_compiled_leaf_tracks_equal_the_reference(name, loop):
    sc = _scene(name)
    n = sc.n_leaves
    lo, hi = (0, n) if n < 10 else (7, n - 3)   # a chunk that is not the whole set
    t = np.arange(121) / 30.0
    fast = _bake_leaves(sc, t, lo, hi, loop)
    ref = _bake_leaves(sc, t, lo, hi, loop, jit=False)
    for k in ("lamina_t", "lamina_r", "petiole_r", "petiole_s"):
        assert fast[k].shape == ref[k].shape == (hi - lo, t.size, ref[k].shape[-1]), k
        np.testing.assert_allclose(fast[k], ref[k], atol=1e-12, rtol=0, err_msg=k)
    for k in ("lamina_r", "petiole_r"):  # continuous in sign, unit
        q = fast[k]
        assert np.all(np.sum(q[:, 1:-1] * q[:, :-2], -1) >= 0), k
        np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    m_fast = leaf_tracks(sc, t, lo, hi)
    m_ref = leaf_tracks(sc, t, lo, hi, jit=False)
    for a, b in zip(m_fast, m_ref, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)


def _two_pass_tracks(sc, t, lo, hi):
    """The route the one-pass tracks kernel replaced: ``poses_into``'s ``local``, the
    ``leaf_tracks`` kernel on it (petiole), then ``local · F`` (``_apply_flutter``) and
    ``leaf_tracks`` again (lamina)."""
    from leafwind.export._bake import _local, lamina_key

    kern = get_kernels()
    local = _local(sc, t, lo, hi, True)
    n, nt = local.shape[:2]
    out = [np.empty((n, nt, k)) for k in (3, 4, 4, 3)]
    scale = np.ascontiguousarray(sc.leaf_scale[lo:hi], dtype=np.float64)
    pl = float(sc.leaf_spec.petiole_length)
    kern["leaf_tracks"](local, scale, pl, *out)
    lam = np.ascontiguousarray(lamina_key(sc, local, t, lo, hi))
    kern["leaf_tracks"](lam, scale, pl, out[0], out[1], np.empty((n, nt, 4)),
                        np.empty((n, nt, 3)))
    return dict(zip(("lamina_t", "lamina_r", "petiole_r", "petiole_s"), out, strict=True))


@needs_jit
@pytest.mark.parametrize("name", ["default", "twig", "rigid", "threaded"])
def test_one_pass_tracks_equal_the_two_pass_route_bit_for_bit(name):
    """The glTF bake's one compiled pass gives the same bits as poses_into's local, the
    flutter and the tracks kernel in turn (so the files are the same bytes), with flutter
    on and off, and with the leaves split over the engine's threads."""
    sc = load_scene()
    sc = {"default": sc, "twig": sc.with_(layout={"kind": "twig", "pairs": 3}),
          "rigid": sc.with_(layout={"kind": "canopy", "count": 60},
                            motion={"flutter": 0, "bend": 0}),
          "threaded": sc.with_(layout={"kind": "canopy", "count": 700})}[name]
    n = sc.n_leaves
    lo, hi = (0, n) if n < 10 else (5, n - 2)
    t = np.arange(97) / 30.0
    if name == "threaded":
        assert (hi - lo) * t.size >= 1 << 16 and sc.rig._engine().threads > 1
    fast = _bake_leaves(sc, t, lo, hi, False)
    ref = _two_pass_tracks(sc, t, lo, hi)
    assert (sc.rig.flutter is None) == (name == "rigid")
    for k, v in ref.items():
        assert fast[k].shape == v.shape, k
        assert np.array_equal(fast[k], v), (k, np.abs(fast[k] - v).max())


@needs_jit
@pytest.mark.parametrize("name", ["default", "twig", "tree", "canopy", "anchored"])
def test_compiled_usd_samples_equal_the_reference(name):
    pytest.importorskip("pxr")
    from leafwind.export._bake import _nearest_rigid
    from leafwind.export.usd import _leaf_samples

    sc = _scene(name)
    t = np.arange(91) / 30.0
    att = _nearest_rigid(sc.rig.attachment)
    fast = _leaf_samples(sc, t, 5, 80, att)
    ref = _leaf_samples(sc, t, 5, 80, att, jit=False)
    for a, b in zip(fast, ref, strict=True):
        assert a.shape == b.shape
    np.testing.assert_allclose(fast[0], ref[0], atol=1e-12, rtol=0)   # positions
    np.testing.assert_allclose(fast[2], ref[2], atol=1e-12, rtol=0)   # scales
    q, r = fast[1], ref[1]
    # signs continuous along each track (the first key w ≥ 0), as the reference's
    assert np.all(np.sum(q[:, 1:] * q[:, :-1], -1) >= 0) and np.all(q[:, 0, 3] >= 0)
    np.testing.assert_allclose(q, r, atol=1e-12, rtol=0)
    # continued from the key before: the same tracks, the signs carried on
    prev = -fast[1][:, 35]                      # key 40, the one before 41
    cont = _leaf_samples(sc, t, 41, 80, att, prev=prev)[1]
    cont_ref = _leaf_samples(sc, t, 41, 80, att, prev=prev, jit=False)[1]
    np.testing.assert_allclose(cont, -q[:, 36:], atol=1e-12, rtol=0)
    np.testing.assert_allclose(cont_ref, -q[:, 36:], atol=1e-12, rtol=0)
    # into the caller's arrays, one key left free before the computed ones (the USD
    # bake's slot for the key carried from the window before), both paths
    for jit in (None, False):
        n2 = 2 * sc.n_leaves
        out = tuple(np.full((n2, 76, k), 7.0) for k in (3, 4, 3))
        got = _leaf_samples(sc, t, 5, 80, att, out=out, jit=jit)
        assert all(g is o for g, o in zip(got, out, strict=True))
        for g, r in zip(got, (fast[0], q, fast[2]), strict=True):
            assert np.all(g[:, 0] == 7.0)
            np.testing.assert_allclose(g[:, 1:], r, atol=1e-12, rtol=0)


def test_vt_rows_make_what_from_numpy_makes():
    """The in-place VtArray fill gives the arrays ``FromNumpy`` gives, for the instancer's
    vector and quaternion types, and falls back to it for other layouts."""
    pytest.importorskip("pxr")
    from pxr import Vt

    from leafwind.export.usd import _vt_in_place, vt_rows

    rng = np.random.default_rng(3)
    for make, k in ((Vt.Vec3fArray, 3), (Vt.QuatfArray, 4)):
        # the in-place fill is what this usd-core takes (else the bake is ~2x slower)
        assert _vt_in_place(make, k)
        rows = rng.normal(size=(1001, k)).astype(np.float32)
        expected = make.FromNumpy(rows)
        with pytest.MonkeyPatch.context() as mp:   # the fill, not FromNumpy, made it
            mp.setattr(make, "FromNumpy", None, raising=False)
            got = vt_rows(make, rows)
        assert got == expected
        strided = rng.normal(size=(50, 2 * k)).astype(np.float32)[:, ::2]
        assert vt_rows(make, strided) == make.FromNumpy(np.ascontiguousarray(strided))
        assert len(vt_rows(make, rows[:0])) == 0


@needs_jit
def test_compiled_usd_rows_equal_the_numpy_rows():
    """Positions, orientations, scales, velocities, angular velocities and extents of
    the compiled pass equal the numpy path's (float32, within a rounding)."""
    from leafwind.export._usd_kernels import instance_rows
    from leafwind.export.keyframes import quat_continuous

    rng = np.random.default_rng(4)
    m, k = 50, 9
    pos = rng.normal(size=(m, k, 3))
    quat = quat_continuous(rng.normal(size=(m, k, 4)) + np.array([0, 0, 0, 3.0]))
    scl = rng.uniform(0.5, 2, size=(m, k, 3))
    times = np.cumsum(rng.uniform(0.01, 0.1, k))
    bounds = (rng.normal(size=(m, 3)), rng.uniform(0.05, 0.7, size=(m, 3)))
    # turns of about 10-60° between keys (atan2), and of under 1° (its series)
    small = quat_continuous(rng.normal(size=(m, k, 4)) * 0.005 + np.array([0, 0, 0, 1.0]))
    for s, q in ((scl, quat), (scl[:, :1], quat), (scl, small)):
        fast = instance_rows(pos, q, s, times, bounds, velocities=True)
        ref = instance_rows(pos, q, s, times, bounds, velocities=True, jit=False)
        assert fast.keys() == ref.keys()
        for name, a in fast.items():
            if a is None:
                assert ref[name] is None and s.shape[1] == 1 and name == "scales"
                continue
            assert a.dtype == np.float32 and a.shape == ref[name].shape
            np.testing.assert_allclose(a, ref[name], rtol=2e-7, atol=1e-6, err_msg=name)
        # the last key repeats the velocity before it
        assert np.array_equal(fast["velocities"][-1], fast["velocities"][-2])
    np.testing.assert_allclose(ref["velocities"][2], (pos[:, 3] - pos[:, 2])
                               / (times[3] - times[2]), rtol=1e-6)


@needs_jit
@pytest.mark.parametrize("name", ["default", "twig", "tree", "canopy", "canopy2000"])
def test_compiled_branch_tracks_equal_the_reference(name):
    """Branches in their parents' frames from the compiled branch frames (3×3 products and
    the compiled quaternions) equal the numpy reference (BranchSet.poses, 4×4 inverse and
    product, quat_from_mat), the numpy reference in passes of keys (two at 2,000 leaves)."""
    from leafwind.export._bake import _bake_branches, branch_world

    sc = (load_scene().with_(layout={"kind": "canopy", "count": 2000})
          if name == "canopy2000" else _scene(name))
    rig = sc.rig
    t = np.arange(121) / 30.0
    fast = _bake_branches(rig, t, branch_world(rig, t))
    ref = _bake_branches(rig, t)
    for a, b in zip(fast, ref, strict=True):
        assert a.shape == b.shape and np.isfinite(a).all()
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0)
    q = fast[1]
    assert np.all(np.sum(q[:, 1:] * q[:, :-1], -1) >= 0)  # continuous in sign


@needs_jit
@pytest.mark.parametrize("name", ["twig", "tree", "canopy"])
def test_compiled_usd_branch_samples_equal_the_reference(name):
    """The branch instancer's world positions and orientations (signs continued from the
    key before) from the compiled branch frames equal ``BranchSet.poses``' (1e-12)."""
    pytest.importorskip("pxr")
    from leafwind.export._bake import branch_world
    from leafwind.export.usd import _branch_samples

    sc = _scene(name)
    t = np.arange(40) / 30.0
    prev = -_branch_samples(sc, t[:1], None, None, jit=False)[1][:, 0]
    fast = _branch_samples(sc, t[1:], branch_world(sc.rig, t[1:]), prev)
    ref = _branch_samples(sc, t[1:], None, prev, jit=False)
    np.testing.assert_allclose(fast[0], ref[0], atol=1e-12, rtol=0)
    np.testing.assert_allclose(fast[1], ref[1], atol=1e-12, rtol=0)
    assert np.all(np.sum(fast[1][:, 0] * prev, -1) >= 0)
    np.testing.assert_allclose(fast[0], sc.poses(t[1:]).branch[..., :3, 3], atol=1e-12)
