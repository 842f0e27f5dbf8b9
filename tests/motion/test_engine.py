"""The fast world-pose path gives the same transforms as Rig.poses (to float rounding)."""

import numpy as np
import pytest

from leafwind.motion import ChannelDrive, Wind, build_rig, canopy, twig
from leafwind.motion.engine import DriveReader, branch_entries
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
                                  Wind.preset("calm", gustiness=0.0)])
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
    p = rig.poses(t)
    got = np.moveaxis(branch_entries(rig.branches, t), (0, 1), (2, 1))
    assert np.allclose(got, p.branch[:, :, :3, :].reshape(len(rig.branches), t.size, 12),
                       atol=1e-12)
    out = np.full_like(p.world, np.nan)
    w = rig.world(t, out=out)
    assert w is out
    assert np.allclose(w, p.world, atol=1e-12, rtol=0)
    # Reused buffer, another block of frames: still exact.
    assert np.allclose(rig.world(t + 1.0, out=out), rig.poses(t + 1.0).world, atol=1e-12)


def test_world_single_trig_is_rigid_and_close():
    rig = build_rig(canopy(400, rng=0), wind=Wind.preset("breeze"), rng=0)
    t = np.arange(5) / 30.0
    w = rig.world(t, trig="single")
    ref = rig.poses(t).world
    assert np.allclose(w, ref, atol=1e-6, rtol=0)
    # The attachment carries each leaf's size, so compare the metric with the exact one.
    r, r0 = w[..., :3, :3], ref[..., :3, :3]
    gram = np.swapaxes(r, -1, -2) @ r
    assert np.allclose(gram, np.swapaxes(r0, -1, -2) @ r0, atol=1e-6)
    assert np.allclose(w[..., 3, :], [0, 0, 0, 1])


def test_world_many_frames_chunks_over_time():
    rig = build_rig(twig(rng=0), rng=0)  # few leaves, many frames: chunks split the frames
    t = np.arange(20_000) / 60.0
    assert np.allclose(rig.world(t), rig.poses(t).world, atol=1e-12)
