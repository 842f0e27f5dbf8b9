"""Rig.poses (hence Scene.poses and the poses file) from the compiled kernels equals the
numpy reference (``jit=False``) in every array, to 1e-12 in float64."""

import warnings

import numpy as np
import pytest

from leafwind.errors import MotionError
from leafwind.motion._kernels import get_kernels
from leafwind.motion.engine import WorldPoseEngine
from leafwind.scene import load_scene
from leafwind.scene.poses_file import POSES_ARRAYS, poses_arrays

needs_jit = pytest.mark.skipif(get_kernels() is None, reason="numba unavailable or disabled")

FIELDS = ("noise", "angles", "displacement", "local", "world", "base", "branch")


def _scenes():
    sc = load_scene()
    return {
        "default": sc,
        "twig": sc.with_(layout={"kind": "twig", "pairs": 4}),
        "canopy": sc.with_(layout={"kind": "canopy", "count": 200},
                           wind={"sync": 0.3}),
        "anchored": sc.with_(layout={"kind": "canopy", "count": 200},
                             motion={"x": {"anchored": True, "period": 12.0}}),
        # A fine gust field: many lattice nodes over the canopy, blended at every leaf.
        "field": sc.with_(layout={"kind": "canopy", "count": 200},
                          wind={"gust_length": 0.4, "gustiness": 0.7}),
        "tree": sc.with_(layout={"kind": "tree", "count": 60}, wind={"preset": "gale"}),
    }


@needs_jit
@pytest.mark.parametrize("name", ["default", "twig", "canopy", "anchored", "field", "tree"])
def test_compiled_poses_equal_the_numpy_reference(name):
    sc = _scenes()[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rig = sc.rig
    # Negative times, a frame run, and times past an anchored path into its mirror.
    t = np.concatenate([[-3.7], sc.times()[:40], [17.3, 29.9, 123.456]])
    fast, ref = rig.poses(t), rig.poses(t, jit=False)
    for f in FIELDS:
        a, b = getattr(fast, f), getattr(ref, f)
        assert a.shape == b.shape and a.dtype == b.dtype == np.float64, f
        assert np.all(np.isfinite(a)), f
        np.testing.assert_allclose(a, b, atol=1e-12, rtol=0, err_msg=f)
    assert np.abs(ref.noise).max() > 0.05  # the leaves do move
    np.testing.assert_array_equal(fast.times, t)
    # Scene.poses takes the compiled path too.
    np.testing.assert_allclose(sc.poses(t[:5]).world, ref.world[:, :5], atol=1e-12, rtol=0)


def _variant(layout, flutter, gust):
    sc = load_scene()
    layout = {"twig": {"kind": "twig", "pairs": 3}, "tree": {"kind": "tree", "count": 40},
              "default": None}[layout]
    over = {} if layout is None else {"layout": layout}
    if not flutter:
        over["motion"] = {"flutter": 0.0, "bend": 0.0}
    # gust_length inf: one travelling gust channel (K = 1); finite: a lattice, blended.
    over["wind"] = {"gust_length": float("inf") if gust == "inf" else 0.03,
                    "gustiness": 0.5}
    return sc.with_(**over)


@needs_jit
@pytest.mark.parametrize("gust", ["finite", "inf"])
@pytest.mark.parametrize("flutter", [True, False])
@pytest.mark.parametrize("layout", ["default", "twig", "tree"])
def test_engine_on_the_packed_rig_equals_the_reference(layout, flutter, gust):
    """The compiled engine builds its kernel inputs from the rig's float64 packing (the
    GPU's packing unrounded) and gives every array and the world pose of the numpy
    reference, 1e-12."""
    from leafwind.motion import pack_rig
    from leafwind.motion.packed import packed_drive

    sc = _variant(layout, flutter, gust)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rig = sc.rig
    assert (rig.flutter is not None) == flutter
    k = max(len(d.gust_lattice) for d in rig.leaves.drives)
    assert rig.leaves.drives[0].gust_weight > 0
    assert k == 1 if gust == "inf" else (k > 1 or layout == "twig")  # a twig spans no node
    eng = WorldPoseEngine(rig)
    pk = eng.packed
    assert pk.dtype == np.float64
    # The one packing: rounded to float32 it is the GPU's, byte for byte.
    gpu = pack_rig(rig)
    for name, a in vars(gpu).items():
        if isinstance(a, np.ndarray):
            b = getattr(pk, name)
            b = b.astype(a.dtype) if b.dtype == np.float64 else b
            assert a.tobytes() == b.tobytes(), name
    # Unrounded, its drives are ChannelDrive's own.
    t = np.concatenate([[-2.5], sc.times()[:12], [41.7]])
    for axis, d in enumerate(rig.leaves.drives):
        np.testing.assert_allclose(packed_drive(pk, "leaf", axis, t), d(t), atol=1e-12,
                                   rtol=0)
    ref = rig.poses(t, jit=False)
    fast = rig.poses(t)
    for f in FIELDS + (("flutter", "bend") if flutter else ()):
        np.testing.assert_allclose(getattr(fast, f), getattr(ref, f), atol=1e-12, rtol=0,
                                   err_msg=f)
    if not flutter:
        assert fast.flutter is None and ref.flutter is None
    np.testing.assert_allclose(eng.world(t), ref.world, atol=1e-12, rtol=0)


@needs_jit
def test_poses_file_arrays_equal_the_reference_in_blocks(monkeypatch):
    import leafwind.scene.poses_file as pf

    sc = _scenes()["canopy"]
    t = sc.times()[:37]
    monkeypatch.setattr(pf, "JIT_BLOCK_LEAF_FRAMES", 27 * 37)  # 27 leaves a block: 8 blocks
    seen = []
    arrays = poses_arrays(sc, t, progress=lambda d, n: seen.append((d, n)))
    assert seen == [(min(200, 27 * (k + 1)) * 37, 200 * 37) for k in range(8)]
    ref = sc.rig.poses(t, jit=False)
    for k in POSES_ARRAYS[1:]:
        np.testing.assert_allclose(arrays[k], getattr(ref, k), atol=1e-12, rtol=0, err_msg=k)
    np.testing.assert_allclose(arrays["branch_world"], ref.branch, atol=1e-12, rtol=0)
    # The numpy path fills blocks of frames (5 a block: 8 blocks), to the same arrays.
    monkeypatch.setattr(pf, "BLOCK_LEAF_FRAMES", 200 * 5)
    monkeypatch.setattr(type(sc.rig), "_engine", lambda self: WorldPoseEngine(self, jit=False))
    seen.clear()
    slow = poses_arrays(sc, t, progress=lambda d, n: seen.append((d, n)))
    assert seen[-1] == (200 * 37, 200 * 37) and len(seen) == 8
    for k in (*POSES_ARRAYS[1:], "branch_world"):
        np.testing.assert_allclose(slow[k], arrays[k], atol=1e-12, rtol=0, err_msg=k)


@needs_jit
def test_poses_file_branch_world_is_every_branch_in_order():
    sc = _scenes()["tree"]
    t = sc.times()[:9]
    arrays = poses_arrays(sc, t)
    ref = sc.rig.poses(t, jit=False)
    nb = len(sc.rig.branches)
    assert arrays["branch_world"].shape == (nb, 9, 4, 4)
    np.testing.assert_allclose(arrays["branch_world"], ref.branch, atol=1e-12, rtol=0)
    # Branch 0 is the trunk, standing at the origin; the leaves hang on the twigs' frames.
    assert np.all(arrays["branch_world"][0, :, :3, 3] == 0.0)
    assert np.array_equal(arrays["branch_parent"], sc.rig.branches.parent)
    assert arrays["branch_parent"][0] == -1
    # world = branch_world[leaf's twig] · attachment · local · F (the flutter, from the file)
    from leafwind.motion import mat_flutter

    bi = arrays["branch_index"]
    f = mat_flutter(arrays["flutter"], arrays["flutter_pivot"][:, None])
    w = arrays["branch_world"][bi] @ arrays["attachment"][:, None] @ arrays["local"] @ f
    np.testing.assert_allclose(w, arrays["world"], atol=1e-12, rtol=0)


@needs_jit
def test_poses_into_checks_its_outputs():
    sc = _scenes()["twig"]
    eng = WorldPoseEngine(sc.rig)
    n, t = sc.n_leaves, np.arange(4) / 30.0
    good = {"noise": np.empty((n, 3, 4)), "angles": np.empty((n, 4, 3)),
            "displacement": np.empty((n, 4, 2)), "local": np.empty((n, 4, 4, 4)),
            "world": np.empty((n, 4, 4, 4))}
    eng.poses_into(t, **good)
    np.testing.assert_allclose(good["world"], sc.rig.poses(t, jit=False).world, atol=1e-12)
    for bad, match in (({"noise": np.empty((n, 3, 3))}, "noise"),
                       ({"world": np.empty((n, 4, 4, 4), np.float32)}, "float32"),  # mixed
                       ({"local": np.empty((n, 8, 4, 4))[:, ::2]}, "local"),
                       ({k: v.astype(np.float16) for k, v in good.items()}, "float64 or")):
        with pytest.raises(MotionError, match=match):
            eng.poses_into(t, **{**good, **bad})
    with pytest.raises(MotionError, match="times"):
        eng.poses_into(np.array([0.0, np.nan, 1.0, 2.0]), **good)



def _within_float32_rounding(a32, ref):
    # docs/poses.md: each value the float64 one rounded once, |x32 − x64| ≤ 2⁻²⁴·|x64|
    # (plus the compiled path's own ~1e-14 against the reference).
    err = np.abs(a32.astype(np.float64) - ref)
    return bool(np.all(err <= 2.0**-24 * np.abs(ref) + 1e-13))


@pytest.mark.parametrize("name", ["default", "canopy"])
def test_float32_arrays_are_the_reference_rounded(name):
    sc = _scenes()[name]
    t = sc.times()[:30]
    a32 = poses_arrays(sc, t, dtype="float32")
    ref = sc.rig.poses(t, jit=False)
    for k, r in [(k, getattr(ref, k)) for k in POSES_ARRAYS[1:]] + [("branch_world",
                                                                     ref.branch)]:
        assert a32[k].dtype == np.float32, k
        assert _within_float32_rounding(a32[k], r), k
        # and not merely close: rounding error, not a float32 computation's
        assert np.max(np.abs(a32[k] - r.astype(np.float32))) <= (
            np.spacing(np.float32(np.abs(r).max()))), k
    assert a32["times"].dtype == np.float64 and a32["attachment"].dtype == np.float64
    with pytest.raises(Exception, match="dtype"):
        poses_arrays(sc, t, dtype="float16")


def test_cli_poses_float32_half_the_file(tmp_path):
    from leafwind.cli import main

    scene = tmp_path / "s.toml"
    scene.write_text("[layout]\nkind = 'canopy'\ncount = 50\n")
    files = {}
    for dt in ("float64", "float32"):
        files[dt] = tmp_path / f"{dt}.npz"
        assert main(["poses", str(scene), "--duration", "2", "-o", str(files[dt]),
                     "--dtype", dt]) == 0
    z64, z32 = np.load(files["float64"]), np.load(files["float32"])
    assert sorted(z64.files) == sorted(z32.files)
    for k in z64.files:
        assert z32[k].shape == z64[k].shape, k
        if k in (*POSES_ARRAYS[1:], "branch_world"):
            assert z32[k].dtype == np.float32
            assert _within_float32_rounding(z32[k], z64[k]), k
        else:
            assert z32[k].dtype == z64[k].dtype, k
    motion = sum(z64[k].nbytes for k in POSES_ARRAYS[1:])
    assert sum(z32[k].nbytes for k in POSES_ARRAYS[1:]) * 2 == motion
    assert files["float32"].stat().st_size < 0.6 * files["float64"].stat().st_size


def test_cli_poses_bad_dtype_one_line(tmp_path, capsys):
    from leafwind.cli import main

    out = tmp_path / "p.npz"
    rc = main(["poses", "--duration", "1", "-o", str(out), "--dtype", "int8"])
    assert rc == 1 and not out.exists()
    assert "--dtype" in capsys.readouterr().err


def test_poses_estimate_is_flat_in_the_frames_and_the_dtype():
    from leafwind._budget import POSES_BLOCK_BYTES, POSES_BYTES_PER_LEAF
    from leafwind.scene.budget import poses_estimate, scene_estimate

    sc = _scenes()["canopy"]  # streamed: a tile, not the file's arrays
    e = {(d, dt): poses_estimate(sc, duration=d, dtype=dt).memory
         for d in (10.0, 100.0) for dt in ("float64", "float32")}
    assert len(set(e.values())) == 1
    assert e[10.0, "float64"] == (scene_estimate(sc).memory + 200 * POSES_BYTES_PER_LEAF
                                  + POSES_BLOCK_BYTES)
