"""GPU motion's structural branches (posed on the CPU each frame) through motion's compiled
branch kernel: the same transforms as ``BranchSet.poses``, in the renderer's upload too,
and the numpy fallback where the kernels are off."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.motion import BranchPoser, BranchSet
from leafwind.render import Renderer
from leafwind.render.renderer import _mat_cols
from leafwind.scene import Scene

TIMES = (0.0, 0.37, 5.0, 123.4)


@pytest.fixture(scope="module")
def canopy():
    return Scene.default().with_(layout={"kind": "canopy", "count": 300})


@pytest.fixture()
def renderer(gl, canopy):
    r = Renderer(canopy, size=(48, 32), samples=0, shadow_size=128, motion="gpu", ctx=gl)
    if r.motion != "gpu":
        r.release()
        pytest.skip("no GPU motion in this context")
    yield r
    r.release()


def _kernels_on() -> bool:
    from leafwind.motion._kernels import get_kernels

    return get_kernels() is not None


def test_structural_set_is_the_rigs_non_bearing_branches(renderer, canopy):
    rig = canopy.rig
    struct = renderer._struct_idx
    assert struct.size and not np.isin(struct, rig.branch_index).any()
    full = rig.branches.poses(np.array(TIMES))[struct]
    np.testing.assert_allclose(renderer._struct_set.poses(np.array(TIMES)), full, atol=1e-12)


def test_renderer_poses_structural_branches_as_branchset(renderer):
    sp = renderer._struct_poses
    assert isinstance(sp, BranchPoser) and sp.branches is renderer._struct_set
    assert sp.jit == _kernels_on()
    for t in TIMES:
        ref = renderer._struct_set.poses([t])[:, 0]
        np.testing.assert_allclose(sp.at(t), ref, rtol=0, atol=1e-12)
        # What the frame uploads for the static tubes is the reference, as float32.
        renderer._update(t)
        got = np.frombuffer(renderer._dyn["struct"].read(), np.float32).reshape(-1, 16)
        np.testing.assert_array_equal(got, _mat_cols(ref))
    a = sp.at(2.5)
    assert sp.at(2.5) is a  # the same frame asked again (shadow pass, redraw)
    assert not np.array_equal(sp.at(2.6), a)  # the branches sway


def test_numpy_fallback_without_the_kernels(renderer, monkeypatch):
    from leafwind.motion import _kernels

    monkeypatch.setattr(_kernels, "get_kernels", lambda: None)
    sp = BranchPoser(renderer._struct_set)
    assert not sp.jit
    for t in TIMES:
        np.testing.assert_allclose(sp.at(t), renderer._struct_set.poses([t])[:, 0],
                                   rtol=0, atol=1e-12)


def test_still_branches_compose_their_rest_frames(renderer):
    if not _kernels_on():
        pytest.skip("motion's compiled kernels are off (numba missing or LEAFWIND_NO_JIT)")
    bs = renderer._struct_set
    still = BranchSet(bs.parent, bs.rest_world, bs.length, bs.thickness, None, None)
    sp = BranchPoser(still)
    assert sp.jit
    for t in TIMES:
        np.testing.assert_allclose(sp.at(t), still.poses([t])[:, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(sp.at(t), bs.rest_world, rtol=0, atol=1e-12)


def test_gpu_motion_falls_back_where_the_axes_read_the_gust_field_apart(gl):
    # The pose pass reads one place in the gust field per leaf for its X, Y and R drives:
    # a rig whose R drive reads elsewhere is posed on the CPU, and says why.
    from leafwind.motion import LeafSet, Rig

    sc = Scene.default().with_(layout={"kind": "canopy", "count": 60},
                               wind={"gust_length": 0.3})
    rig = sc.rig
    lv = rig.leaves
    x, y, r = lv.drives
    assert len(r.gust_lattice) > 2 and np.any(r.gust_frac > 0)
    moved = r.take(np.arange(len(r)))
    moved = type(r)(moved.bank, moved.index, moved.offset, gust=moved.gust_lattice,
                    gust_weight=moved.gust_weight, delay=moved.delay,
                    gust_node=(moved.gust_node + 1) % len(moved.gust_lattice),
                    gust_frac=moved.gust_frac)
    leaves = LeafSet(wx=lv.wx, wy=lv.wy, wr=lv.wr, dx=lv.dx, dy=lv.dy, a=lv.a,
                     drives=(x, y, moved))
    sc.__dict__["rig"] = Rig(rig.branches, leaves, rig.branch_index, rig.attachment)
    rend = Renderer(sc, size=(32, 32), samples=0, shadow_size=128, motion="gpu", ctx=gl)
    try:
        assert rend.motion_used == "cpu"
        assert "gust field" in rend.motion_fallback
    finally:
        rend.release()
    # (The rig as built poses on the GPU: test_render's parity test with a fine field.)
