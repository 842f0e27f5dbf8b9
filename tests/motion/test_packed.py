"""leafwind.motion.packed: the rig as arrays, without GL, held to the CPU definitions."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.motion import mat_leaf_local
from leafwind.motion.packed import (
    PackedRig,
    noise_channels,
    pack_rig,
    packed_channel,
    packed_drive,
)
from leafwind.noise import loop_slopes
from leafwind.scene import Scene, SceneConfig

T = np.linspace(0.0, 9.0, 17)


@pytest.fixture(scope="module")
def canopy():
    # The default branch scene (flutter, a 3-node gust lattice) on a small canopy, with
    # sync so that the common channel's mix is exercised too.
    return Scene.default().with_(layout={"kind": "canopy", "count": 40}, wind={"sync": 0.3})


@pytest.fixture(scope="module")
def packed(canopy):
    return pack_rig(canopy)


def test_shapes_and_dtypes(canopy, packed):
    rig = canopy.rig
    n, nb = len(rig.leaves), len(rig.branches)
    chans = noise_channels(rig)
    shapes = {"noise": (len(chans), max(c.table.size for c in chans), 2),
              "chan_info": (len(chans), 4), "leaf_mix": (5, 3), "twig_mix": (5, 2),
              "leaf_attachment": (n, 3, 4), "leaf_amp": (n, 4), "leaf_disp": (n, 4),
              "leaf_chan": (n, 4), "leaf_offset": (n, 4), "leaf_gust": (n, 2),
              "flutter_chan": (n, 4), "flutter_offset": (n, 4), "flutter_amp": (n, 4),
              "branch_rest": (nb, 3, 4), "branch_sway": (nb, 4), "branch_offset": (nb, 4),
              "branch_gust": (nb, 2), "branch_size": (nb, 4)}
    for name, shape in shapes.items():
        a = getattr(packed, name)
        assert a.shape == shape and a.dtype == np.float32, name
        assert np.isfinite(a).all() and not a.flags.writeable, name
    assert packed.branch_parent.dtype == np.int32 and packed.structural.dtype == bool
    assert packed.leaf_records().shape == (n, 42)
    assert packed.twig_records().shape == (packed.twig_index.size, 26)
    # Every branch is a twig or structural, once; every leaf's twig is a twig.
    both = np.sort(np.concatenate([packed.twig_index, packed.struct_index]))
    assert np.array_equal(both, np.arange(nb)) and packed.struct_index.size > 0
    assert np.array_equal(packed.twig_index[packed.leaf_disp[:, 3].astype(int)],
                          rig.branch_index)
    # Channel rows point inside the table; each channel's slopes are its table's.
    rows = np.concatenate([packed.leaf_chan[:, :3].ravel(), packed.branch_sway[:, 2:].ravel(),
                           packed.flutter_chan[:, :3].ravel()])
    assert rows.min() >= 0 and rows.max() < len(chans) and np.all(rows == np.round(rows))
    for i, c in enumerate(chans):
        s = c.table.size
        assert packed.chan_info[i, 0] == s
        np.testing.assert_allclose(packed.noise[i, :s, 1], loop_slopes(c.table), atol=1e-6)


def test_drives_match_channel_drive(canopy, packed):
    """The packed arrays alone give ChannelDrive.__call__ (own channel, the common mix,
    the gust lattice between nodes), to float32's precision."""
    rig = canopy.rig
    assert packed.leaf_mix[1].min() > 0 and packed.leaf_mix[3].min() > 0   # both mixes on
    assert (packed.leaf_gust[:, 1] > 0).any() and packed.leaf_mix[4, 0] > 1
    for k, d in enumerate(rig.leaves.drives):
        np.testing.assert_allclose(packed_drive(packed, "leaf", k, T), d(T), atol=2e-5)
    for k, d in enumerate(rig.branches.drives):
        np.testing.assert_allclose(packed_drive(packed, "twig", k, T), d(T), atol=2e-5)


def test_poses_from_packed_arrays(canopy, packed):
    """Eqs. (9)-(13) and the branch sway on the packed arrays give Rig.poses (the
    numpy reference): the leaves' local transforms and the branches' world poses."""
    p = canopy.rig.poses(T, jit=False)
    n = [packed_drive(packed, "leaf", k, T) for k in range(3)]
    amp, disp = packed.leaf_amp.astype(float), packed.leaf_disp.astype(float)
    tx, ty = amp[:, 0, None] * n[0], amp[:, 1, None] * n[1]
    tr = amp[:, 2, None] * n[2] + amp[:, 3, None] * tx                       # (13)
    sxy = np.stack([disp[:, 0, None] * n[0], disp[:, 1, None] * n[1]], -1)  # (11), (12)
    local = mat_leaf_local(np.stack([tx, ty, tr], -1), sxy)                 # (9), (10)
    np.testing.assert_allclose(local, p.local, atol=5e-5)
    # Branches: parent(t) . rest . R_Y(ay ny) . R_X(ax nx).
    sw = packed.branch_sway.astype(float)
    phi = np.stack([sw[:, 0, None] * packed_drive(packed, "twig", 0, T),
                    sw[:, 1, None] * packed_drive(packed, "twig", 1, T),
                    np.zeros((packed.n_branches, T.size))], -1)
    sway = mat_leaf_local(phi, np.zeros((*phi.shape[:-1], 2)))
    rest = np.zeros((packed.n_branches, 1, 4, 4))
    rest[:, 0, :3] = packed.branch_rest
    rest[:, 0, 3, 3] = 1.0
    own = rest @ sway
    par = packed.branch_parent
    want = np.where((par >= 0)[:, None, None, None], p.branch[np.maximum(par, 0)] @ own, own)
    np.testing.assert_allclose(want, p.branch, atol=5e-5)


def test_flutter_from_packed_arrays(canopy, packed):
    """The flutter records give FlutterSet's angles and (bend, curl) as the FLUTTER pose
    pass computes them: bands of channel increments over ``flutter_step``."""
    p = canopy.rig.poses(T, jit=False)
    rows = packed.flutter_chan[:, :3].astype(int)
    off = packed.flutter_offset.astype(float)
    amp = packed.flutter_amp.astype(float)
    step, lag = packed.flutter_step, packed.flutter_lag
    assert step > 0 and lag >= 0

    def band(k, t):
        tt = t[None, :] + off[:, k, None]
        return 0.5 * (packed_channel(packed, rows[:, k, None], tt)
                      - packed_channel(packed, rows[:, k, None], tt - step))

    fl = np.stack([amp[:, 0, None] * band(0, T), amp[:, 1, None] * band(1, T)], -1)
    curl = packed_channel(packed, rows[:, 2, None], T[None, :] + off[:, 2, None])
    bd = np.stack([-amp[:, 2, None] * band(0, T - lag), amp[:, 3, None] * (0.5 + 0.5 * curl)], -1)
    np.testing.assert_allclose(fl, p.flutter, atol=2e-5)
    np.testing.assert_allclose(bd, p.bend, atol=2e-5)
    np.testing.assert_allclose(packed.flutter_chan[:, 3], canopy.rig.flutter.pivot, rtol=1e-6)


def test_deterministic_and_bare_rig(canopy, packed):
    again = pack_rig(canopy.with_(layout={"kind": "canopy", "count": 40}, wind={"sync": 0.3}))
    for name, a in vars(packed).items():
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, getattr(again, name)), name
    bare = pack_rig(canopy.rig)   # a rig alone: scale 1, no petiole
    assert isinstance(bare, PackedRig)
    assert np.all(bare.leaf_disp[:, 2] == 1.0) and np.all(bare.leaf_chan[:, 3] == 0.0)
    assert np.array_equal(bare.noise, packed.noise)
    rigid = Scene(SceneConfig()).with_(motion={"flutter": 0.0, "bend": 0.0})
    single = pack_rig(rigid)   # one leaf, the paper's rigid motion: no flutter records
    assert single.flutter_chan is None and single.leaf_records().shape == (1, 30)


def test_float64_form_branch_set_and_bad_input(canopy, packed):
    from leafwind.errors import MotionError
    from leafwind.motion import ChannelDrive, LeafSet, Rig

    p64 = pack_rig(canopy, dtype="float64")
    assert p64.dtype == np.float64 and packed.dtype == np.float32
    rig = canopy.rig
    # Unrounded: the channels' own tables and the drives' own offsets.
    chans = noise_channels(rig)
    for i, c in enumerate(chans):
        assert np.array_equal(p64.noise[i, :c.table.size, 0], c.table)
    assert np.array_equal(p64.leaf_offset[:, 0], rig.leaves.drives[0].offset)
    # A branch set alone: its branch records as the whole rig's, no leaves.
    b = pack_rig(rig.branches, dtype=np.float64)
    assert b.n_leaves == 0 and b.leaf_amp.shape == (0, 4) and b.flutter_chan is None
    assert b.n_branches == p64.n_branches
    for name in ("branch_rest", "branch_offset", "branch_gust", "branch_parent"):
        assert np.array_equal(getattr(b, name), getattr(p64, name)), name
    np.testing.assert_array_equal(packed_drive(b, "twig", 1, T), packed_drive(p64, "twig", 1, T))
    for bad in ("float16", None, "nonsense"):
        with pytest.raises(MotionError) as e:
            pack_rig(canopy, dtype=bad)
        assert e.value.param == "dtype" and "float64" in str(e.value.allowed)
    # Axes at different places in the gust field cannot share the packed gust record.
    d = rig.leaves.drives
    moved = ChannelDrive(d[1].bank, d[1].index, d[1].offset, gust=d[1].gust_lattice,
                         gust_weight=d[1].gust_weight, delay=d[1].delay + 0.5,
                         common=d[1].common, common_weight=d[1].common_weight,
                         gust_node=d[1].gust_node, gust_frac=d[1].gust_frac)
    lv = rig.leaves
    odd = Rig(rig.branches, LeafSet(wx=lv.wx, wy=lv.wy, wr=lv.wr, dx=lv.dx, dy=lv.dy, a=lv.a,
                                    drives=(d[0], moved, d[2])),
              rig.branch_index, rig.attachment)
    with pytest.raises(MotionError, match="gust field"):
        pack_rig(odd)
