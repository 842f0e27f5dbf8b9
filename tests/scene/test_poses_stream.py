"""``leafwind poses`` streams its arrays into the .npz a tile of leaves × frames at a time:
the file equals the in-memory arrays, the memory is a tile's, and an interrupted write
leaves nothing behind."""

import tracemalloc
import zipfile

import numpy as np
import pytest

import leafwind.scene.poses_file as pf
from leafwind.scene import load_scene
from leafwind.scene.poses_file import poses_arrays, stream_poses, write_poses_streamed


def _scenes():
    sc = load_scene().with_(duration=1.0)
    return {
        "default": sc,  # the 48-leaf branch, flutter on
        "twig": sc.with_(layout={"kind": "twig", "pairs": 4}),
        "tree": sc.with_(layout={"kind": "tree", "count": 60}, wind={"preset": "gale"}),
        "rigid": sc.with_(layout={"kind": "twig", "pairs": 3},
                          motion={"flutter": 0.0, "bend": 0.0}),
    }


def _assert_same_file(path, arrays):
    with np.load(path) as z:
        assert list(z.files) == list(arrays)  # same names, same order
        for k, v in arrays.items():
            v = np.asarray(v)
            assert z[k].dtype == v.dtype and z[k].shape == v.shape, k
            np.testing.assert_array_equal(z[k], v, err_msg=k)
    with zipfile.ZipFile(path) as zf:  # deflated, as numpy.savez_compressed writes
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("name", ["default", "twig", "tree", "rigid"])
def test_streamed_file_equals_the_in_memory_arrays(tmp_path, name, dtype):
    sc = _scenes()[name]
    t = sc.times()
    arrays = poses_arrays(sc, t, dtype=dtype)
    assert np.abs(arrays["angles"]).max() > 1e-3  # the leaves move
    # One tile, then tiles that split both the leaves and the frames (tile // branches
    # frames at a time) and write each leaf's frames at their place.
    for tile in (pf.STREAM_LEAF_FRAMES, 97):
        out = tmp_path / f"{name}-{tile}.npz"
        head = stream_poses(sc, out, t, dtype=dtype, tile=tile, head=3)
        _assert_same_file(out, arrays)
        np.testing.assert_array_equal(head["world"], arrays["world"][:3])
        np.testing.assert_array_equal(head["local"], arrays["local"][:3])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{name}-{tile}.npz" for tile in (pf.STREAM_LEAF_FRAMES, 97))  # no scratch left


def test_the_numpy_path_streams_the_same_file(tmp_path, monkeypatch):
    from leafwind.motion.engine import WorldPoseEngine

    monkeypatch.setattr(WorldPoseEngine, "jit", property(lambda self: False))
    sc = _scenes()["default"]
    t = sc.times()[:12]
    arrays = poses_arrays(sc, t)
    stream_poses(sc, tmp_path / "p.npz", t, tile=200)  # 200 // 48 leaves: 4 frames a tile
    _assert_same_file(tmp_path / "p.npz", arrays)


def test_peak_memory_is_a_tile_not_the_file(tmp_path):
    sc = load_scene().with_(layout={"kind": "canopy", "count": 400}, duration=5.0)
    t = sc.times()
    full = sc.n_leaves * t.size * 352  # the file's arrays, float64
    tile = sc.n_leaves * t.size // 10
    sc.rig._engine()  # the scene and its engine are built before we count
    # The same call once before counting: whatever is made lazily on a first call (a
    # kernel loaded from numba's cache for a signature not used yet in this process, a
    # worker pool) is made then, so the count is the same whichever tests ran before.
    stream_poses(sc, tmp_path / "warm.npz", t, tile=tile)
    tracemalloc.start()
    try:
        stream_poses(sc, tmp_path / "p.npz", t, tile=tile)
        _, streamed = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        poses_arrays(sc, t)
        _, in_memory = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert in_memory > full  # the in-memory path does hold the arrays
    # a tile of arrays (352 bytes a leaf-frame), its branch frames, the copy buffer
    assert streamed < 3 * tile * 352 + (2 << 20), (streamed, full)
    assert streamed < full / 3


def test_an_interrupted_write_leaves_the_older_file(tmp_path, monkeypatch):
    sc = _scenes()["twig"]
    out = tmp_path / "p.npz"
    out.write_bytes(b"older output")
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    real = pf._write_tile
    monkeypatch.setattr(pf, "_write_tile", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_poses_streamed(out, sc)
    assert out.read_bytes() == b"older output"
    assert [p.name for p in tmp_path.iterdir()] == ["p.npz"]  # no temp file, no scratch
    fresh = tmp_path / "fresh.npz"
    with pytest.raises(KeyboardInterrupt):
        calls.clear()
        write_poses_streamed(fresh, sc)
    assert not fresh.exists() and [p.name for p in tmp_path.iterdir()] == ["p.npz"]


def test_no_room_for_the_scratch_arrays_is_refused_before_the_work(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    from leafwind.errors import ExportError

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**6, 10**6 - 1000, 1000))
    monkeypatch.setattr(pf, "_write_tile", lambda *a, **k: pytest.fail("work was started"))
    with pytest.raises(ExportError) as err:
        write_poses_streamed(tmp_path / "p.npz", _scenes()["twig"])
    assert err.value.param == "output" and "scratch space" in str(err.value)
    assert list(tmp_path.iterdir()) == []
