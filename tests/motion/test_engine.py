"""The fast world-pose path gives the same transforms as Rig.poses (to float rounding)."""

import numpy as np
import pytest

from leafwind.errors import MotionError
from leafwind.motion import (
    BranchSet,
    ChannelDrive,
    Rig,
    Wind,
    build_rig,
    canopy,
    single_leaf,
    twig,
)
from leafwind.motion._kernels import get_kernels
from leafwind.motion.engine import DriveReader, WorldPoseEngine, branch_entries
from leafwind.noise import NoiseChannel, loop_interp
from leafwind.noise.interp import loop_cubic_coeffs


def test_cubic_coeffs_reproduce_loop_interp():
    ch = NoiseChannel(beta=1.7, period=4.0, seed=5)
    c = loop_cubic_coeffs(ch.table)
    u = np.linspace(-70.3, 300.7, 2001)
    pos = np.mod(u, ch.table.size)
    k = np.floor(pos).astype(int)
    f = pos - k
    v = c[k, 0] + f * (c[k, 1] + f * (c[k, 2] + f * c[k, 3]))
    assert np.allclose(v, loop_interp(ch.table, u), atol=1e-14, rtol=0)


@pytest.mark.parametrize("wind", [Wind.preset("breeze"), Wind.preset("gale", sync=0.4),
                                  Wind.preset("calm", gustiness=0.0),
                                  Wind.preset("breeze", gust_length=0.4, gustiness=0.7)])
def test_drive_reader_matches_channel_drive(wind):
    rig = build_rig(canopy(500, rng=3), wind=wind, rng=3)
    t = np.linspace(-3.0, 40.0, 17)
    for drive in rig.leaves.drives:
        rd = DriveReader(drive)
        got = rd.eval(slice(0, len(drive)), t, rd.common_values(t)).T
        assert np.allclose(got, drive(t), atol=1e-12, rtol=0)


def test_drive_reader_single_channel():
    ch = NoiseChannel(beta=2.2, period=3.0, phase=0.4, seed=9)
    d = ChannelDrive.single(ch)
    t = np.linspace(0.0, 9.0, 50)
    assert np.allclose(DriveReader(d).eval(slice(0, 1), t, None)[:, 0], ch(t), atol=1e-14)


@pytest.mark.parametrize("layout", [canopy(700, rng=1), twig(rng=2)])
def test_world_matches_poses(layout):
    rig = build_rig(layout, wind=Wind.preset("fresh-breeze", sync=0.2), rng=4)
    t = np.arange(9) / 30.0 + 12.0
    p = rig.poses(t, jit=False)
    got = np.moveaxis(branch_entries(rig.branches, t), (0, 1), (2, 1))
    assert np.allclose(got, p.branch[:, :, :3, :].reshape(len(rig.branches), t.size, 12),
                       atol=1e-12)
    out = np.full_like(p.world, np.nan)
    w = rig.world(t, out=out)
    assert w is out
    assert np.allclose(w, p.world, atol=1e-12, rtol=0)
    # Reused buffer, another block of frames: still exact.
    assert np.allclose(rig.world(t + 1.0, out=out), rig.poses(t + 1.0, jit=False).world,
                       atol=1e-12)


def test_world_single_trig_is_rigid_and_close():
    rig = build_rig(canopy(400, rng=0), wind=Wind.preset("breeze"), rng=0)
    t = np.arange(5) / 30.0
    w = rig.world(t, trig="single")
    ref = rig.poses(t, jit=False).world
    assert np.allclose(w, ref, atol=1e-6, rtol=0)
    # The attachment carries each leaf's size, so compare the metric with the exact one.
    r, r0 = w[..., :3, :3], ref[..., :3, :3]
    gram = np.swapaxes(r, -1, -2) @ r
    assert np.allclose(gram, np.swapaxes(r0, -1, -2) @ r0, atol=1e-6)
    assert np.allclose(w[..., 3, :], [0, 0, 0, 1])


def test_world_many_frames_chunks_over_time():
    rig = build_rig(twig(rng=0), rng=0)  # few leaves, many frames: chunks split the frames
    t = np.arange(20_000) / 60.0
    assert np.allclose(rig.world(t), rig.poses(t, jit=False).world, atol=1e-12)


# --------------------------------------------------------------- compiled kernels
needs_jit = pytest.mark.skipif(get_kernels() is None, reason="numba unavailable or disabled")


@needs_jit
@pytest.mark.parametrize("wind", [Wind.preset("breeze"), Wind.preset("gale", sync=0.4),
                                  Wind.preset("calm", gustiness=0.0),
                                  Wind.preset("breeze", sync=1.0, gustiness=0.0),
                                  Wind.preset("breeze", gust_length=0.4, gustiness=0.7)])
@pytest.mark.parametrize("layout", [canopy(300, rng=5), twig(rng=1), single_leaf()])
def test_jit_and_numpy_paths_match_poses(layout, wind):
    rig = build_rig(layout, wind=wind, rng=2)
    t = np.concatenate([np.arange(7) / 30.0 - 5.0, [123.456, 1e3 + 0.1]])
    ref = rig.poses(t, jit=False)
    fast = WorldPoseEngine(rig, jit=True)
    slow = WorldPoseEngine(rig, jit=False)
    assert fast.jit and not slow.jit
    w_fast, w_slow = fast.world(t), slow.world(t)
    assert np.allclose(w_fast, ref.world, atol=1e-12, rtol=0)
    assert np.allclose(w_slow, ref.world, atol=1e-12, rtol=0)
    assert np.allclose(w_fast, w_slow, atol=1e-12, rtol=0)
    nb = len(rig.branches)
    assert np.allclose(fast.branch_world(t), ref.branch[:, :, :3, :].reshape(nb, t.size, 12),
                       atol=1e-12, rtol=0)
    assert np.allclose(slow.branch_world(t), fast.branch_world(t), atol=1e-12, rtol=0)


@needs_jit
def test_jit_threads_blocks_and_outputs():
    rig = build_rig(canopy(1000, rng=0), wind=Wind.preset("breeze"), rng=0)
    t = np.arange(70) / 30.0  # 70 000 leaf-frames: threaded, blocks cross leaf boundaries
    ref = rig.poses(t, jit=False).world
    for threads in (1, 3):
        assert np.allclose(WorldPoseEngine(rig, threads=threads).world(t), ref, atol=1e-12)
    eng = WorldPoseEngine(rig, jit=True)
    # A strided (non-contiguous) output, and precomputed branch poses.
    big = np.full((rig.leaves.n, 2 * t.size, 4, 4), np.nan)
    view = big[:, ::2]
    assert eng.world(t, out=view) is view
    assert np.allclose(view, ref, atol=1e-12)
    assert np.all(np.isnan(big[:, 1::2]))
    branch = rig.branches.poses(t)
    assert np.allclose(eng.world(t, branch=branch), ref, atol=1e-12)


@needs_jit
def test_jit_static_branches():
    rig = build_rig(twig(rng=3), rng=3)
    br = rig.branches
    static = BranchSet(br.parent, br.rest_world, br.length, br.thickness)
    rig2 = Rig(static, rig.leaves, rig.branch_index, rig.attachment)
    t = np.arange(5) / 10.0
    assert np.allclose(WorldPoseEngine(rig2, jit=True).world(t),
                       rig2.poses(t, jit=False).world,
                       atol=1e-12)


@needs_jit
def test_jit_sincos_matches_libm():
    from leafwind.motion import _kernels

    k = get_kernels()
    g = np.random.default_rng(0)
    quarter = np.pi / 4 * np.arange(-80, 81)  # quadrant boundaries, both sides
    x = np.concatenate([g.uniform(-1.0, 1.0, 5000), g.uniform(-40.0, 40.0, 5000),
                        quarter, np.nextafter(quarter, 0.0), np.nextafter(quarter, 9.0),
                        [0.0, -0.0, 1e-300]])
    s, c = np.empty_like(x), np.empty_like(x)
    k["sincos"](x, s, c)
    assert np.allclose(s, np.sin(x), atol=4e-16, rtol=0)
    assert np.allclose(c, np.cos(x), atol=4e-16, rtol=0)
    # A block with a huge angle falls back to libm for the whole block.
    y = np.array([0.3, 2e6, -7.0])
    s, c = np.empty_like(y), np.empty_like(y)
    _kernels._sincos_block(y, s, c, y.size)
    assert np.allclose(s, np.sin(y), atol=1e-15) and np.allclose(c, np.cos(y), atol=1e-15)


def test_no_jit_env_forces_numpy(monkeypatch):
    from leafwind.motion import _kernels

    monkeypatch.setenv("LEAFWIND_NO_JIT", "1")
    from leafwind._jit import LazyKernel

    # A fresh, not yet built kernel holder, so that the environment is read again.
    monkeypatch.setattr(_kernels, "_KERNELS", LazyKernel(_kernels._build))
    rig = build_rig(twig(rng=0), rng=0)
    eng = WorldPoseEngine(rig)
    assert not eng.jit
    with pytest.raises(MotionError, match="numba"):
        WorldPoseEngine(rig, jit=True)
    t = np.arange(4) / 30.0
    assert np.allclose(eng.world(t), rig.poses(t, jit=False).world, atol=1e-12)
    # Rig.poses falls back to the numpy reference; asking for the kernels is refused.
    p = rig.poses(t)
    np.testing.assert_array_equal(p.world, rig.poses(t, jit=False).world)
    with pytest.raises(MotionError, match="numba"):
        rig.poses(t, jit=True)
