"""Weber & Penn trees and groves: structure, attachment, standing on the ground, bark, seeds."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.errors import MotionError
from leafwind.motion import TREE_PRESETS, Wind, build_rig, grove, tree
from leafwind.motion._weber_penn import TrunkTube

PRESETS = ("cornus-walteri", "branch", "columnar", "spreading")
#: The two presets of the default suite; the larger two run with the slow tests.
EACH = [p if p in ("cornus-walteri", "branch") else pytest.param(p, marks=pytest.mark.slow)
        for p in PRESETS]
FIELDS = ("parent", "branch_rest", "branch_length", "branch_thickness", "leaf_branch",
          "leaf_rest", "leaf_scale", "branch_top", "branch_stem")


def _tips(lay):
    return lay.branch_rest[:, :3, 3] + lay.branch_length[:, None] * lay.branch_rest[:, :3, 2]


def _lateral(lay):
    """Branches that start on their parent's side (not at its tip: a chain's next segment
    or a fork): the children of the model."""
    par = lay.parent
    has = par >= 0
    at_tip = np.zeros(par.size, dtype=bool)
    at_tip[has] = np.linalg.norm(lay.branch_rest[has, :3, 3] - _tips(lay)[par[has]],
                                 axis=1) < 1e-9
    return has & ~at_tip


def _levels(lay):
    """Level of each branch: 0 the trunk's segments, +1 at each lateral start."""
    lev = np.zeros(lay.parent.size, dtype=int)
    lat = _lateral(lay)
    for b in range(lay.parent.size):
        p = lay.parent[b]
        if p >= 0:
            lev[b] = lev[p] + int(lat[b])
    return lev


def _radius_at(lay, b, t):
    r0 = 0.5 * lay.branch_thickness[b]
    return r0 + (lay.top_ratio[b] * r0 - r0) * t


def test_presets_are_the_files():
    assert set(PRESETS) == set(TREE_PRESETS)


@pytest.mark.parametrize("preset", EACH)
def test_root_stands_still_and_every_leaf_stays_on_its_twig(preset):
    lay = tree(120, preset=preset, rng=4)
    rig = build_rig(lay, wind=Wind.preset("gale"), rng=4)
    times = np.linspace(0.0, 60.0, 97)
    p = rig.poses(times)
    roots = np.flatnonzero(lay.parent < 0)
    assert roots.tolist() == [0]
    base0 = lay.branch_rest[0, :3, 3]
    assert np.allclose(p.branch[0, :, :3, 3], base0, atol=1e-12)
    if preset != "branch":
        assert base0[1] == 0.0 and lay.ground == 0.0
    # Petiole base (the leaf frame's origin with no local motion) on its twig's axis.
    twig = p.branch[lay.leaf_branch]                               # (L, T, 4, 4)
    rel = p.base[:, :, :3, 3] - twig[:, :, :3, 3]
    along = np.einsum("ltk,ltk->lt", rel, twig[:, :, :3, 2])
    off = rel - along[..., None] * twig[:, :, :3, 2]
    assert np.max(np.linalg.norm(off, axis=-1)) < 1e-9
    ell = lay.branch_length[lay.leaf_branch][:, None]
    assert np.all(along > 0.0) and np.all(along <= ell + 1e-9)
    # The branches do move (the gale reaches the trunk too).
    assert np.ptp(p.branch[-1, :, :3, 3], axis=0).max() > 1e-3


def test_grove_trunks_stand_on_the_ground_for_all_t():
    lay = grove(3, n_leaves=30, rng=2)
    p = build_rig(lay, wind=Wind.preset("gale"), rng=2).poses(np.linspace(0, 40, 41))
    roots = np.flatnonzero(lay.parent < 0)
    assert roots.size == 3 and roots[0] == 0
    assert np.all(p.branch[roots, :, 1, 3] == 0.0)
    assert np.allclose(p.branch[roots, :, :3, 3], lay.branch_rest[roots, None, :3, 3], atol=1e-12)


def test_cornus_walteri_structure_as_documented():
    lay = tree(preset="cornus-walteri", rng=0)
    lev = _levels(lay)
    bearing = np.zeros(lay.parent.size, dtype=bool)
    bearing[lay.leaf_branch] = True
    # Trunk, main branches, side branches, twigs: 3 levels below the trunk.
    assert lev.max() == 3
    assert np.all(bearing == (lev == 3))
    assert lay.n_leaves == 3000
    # The trunk: one chain of 6 segments; the main branches: 14 stems of 5 segments.
    stems = np.unique(lay.branch_stem)
    per_stem = np.bincount(lay.branch_stem)[stems]
    assert np.sum(lev == 0) == 6
    s1 = stems[lev[stems] == 1]
    assert s1.size == 14 and np.all(np.bincount(lay.branch_stem)[s1] == 5)
    s2 = stems[lev[stems] == 2]
    assert 60 <= s2.size <= 140 and np.all(np.bincount(lay.branch_stem)[s2] == 3)
    # Twigs: straight, one segment, every one 3 leaf pairs (the last may have fewer).
    s3 = stems[lev[stems] == 3]
    assert np.all(per_stem[lev[stems] == 3] == 1)
    assert s3.size == 500 and np.all(np.bincount(lay.leaf_branch)[s3] == 6)
    # GPU pose pass's rule: no structural branch or twig hangs on a twig.
    assert not np.any(bearing[lay.parent[lay.parent >= 0]])


def test_main_branches_are_opposite_and_decussate():
    lay = tree(preset="cornus-walteri", rng=1)
    lev = _levels(lay)
    first = np.flatnonzero((lev == 1) & _lateral(lay))
    assert first.size == 14
    d = lay.branch_rest[first, :3, 2]
    # Horizontal direction of each: pairs opposite, successive pairs about 90° apart
    # (rotate 90 ± 10 and the trunk's own wiggle).
    h = d[:, [0, 2]] / np.linalg.norm(d[:, [0, 2]], axis=1, keepdims=True)
    az = np.degrees(np.arctan2(h[:, 1], h[:, 0]))
    pair = (az[1::2] - az[0::2]) % 360
    assert np.allclose(pair, 180.0, atol=15.0)
    step = np.abs((az[2::2] - az[0:-2:2] + 180) % 360 - 180)
    assert np.all((step > 60) & (step < 120))


@pytest.mark.parametrize("preset", EACH)
def test_leaves_are_opposite_and_decussate_facing_up(preset):
    lay = tree(preset=preset, rng=3)
    twigs = np.unique(lay.leaf_branch)
    per = np.bincount(lay.leaf_branch)[twigs]
    full = twigs[per == per.max()]
    n = per.max()
    sel = np.flatnonzero(np.isin(lay.leaf_branch, full))
    rest = lay.leaf_rest[sel].reshape(full.size, n, 4, 4)
    tw = lay.branch_rest[full]
    z, x = tw[:, None, :3, 2], tw[:, None, :3, 0]
    y = tw[:, None, :3, 1]
    pz = rest[:, :, :3, 2]
    radial = pz - np.sum(pz * z, -1, keepdims=True) * z
    az = np.arctan2(np.sum(radial * y, -1), np.sum(radial * x, -1))   # (twigs, 2·pairs)
    # Two leaves of a node 180° apart; successive nodes 90° apart.
    within = np.degrees((az[:, 1::2] - az[:, 0::2]) % (2 * np.pi))
    assert np.allclose(within, 180.0, atol=1e-6)
    between = np.degrees(np.abs((az[:, 2::2] - az[:, 0:-2:2] + np.pi) % (2 * np.pi) - np.pi))
    assert np.allclose(between, 90.0, atol=1e-6)
    # Nodes of a pair at one point on the twig axis.
    o = rest[:, :, :3, 3]
    assert np.allclose(o[:, 0::2], o[:, 1::2], atol=1e-12)
    # Lamina facing the light: the normal (+Y of the leaf frame) has an upward part.
    assert np.all(lay.leaf_rest[:, 1, 1] > 0.0)


@pytest.mark.parametrize("preset", EACH)
def test_children_start_on_the_bark_and_point_away(preset):
    lay = tree(preset=preset, rng=5)
    lat = np.flatnonzero(_lateral(lay))
    par = lay.parent[lat]
    pb, pz = lay.branch_rest[par, :3, 3], lay.branch_rest[par, :3, 2]
    rel = lay.branch_rest[lat, :3, 3] - pb
    t = np.einsum("nk,nk->n", rel, pz)
    assert np.all(t >= -1e-12) and np.all(t <= lay.branch_length[par] + 1e-12)
    out = rel - t[:, None] * pz
    dist = np.linalg.norm(out, axis=1)
    r = _radius_at(lay, par, t / lay.branch_length[par])
    assert np.allclose(dist, r, rtol=1e-9, atol=1e-12)
    outward = out / dist[:, None]
    assert np.all(np.einsum("nk,nk->n", lay.branch_rest[lat, :3, 2], outward) > 0.05)


@pytest.mark.parametrize("preset", EACH)
def test_no_branch_enters_the_trunk(preset):
    lay = tree(preset=preset, rng=6)
    lev = _levels(lay)
    trunk = np.flatnonzero(lev == 0)
    tips = _tips(lay)
    r0 = 0.5 * lay.branch_thickness
    tube = TrunkTube(lay.branch_rest[trunk, :3, 3], tips[trunk], r0[trunk],
                     r0[trunk] * lay.top_ratio[trunk])
    others = np.flatnonzero(lev > 0)
    s = np.linspace(0.0, 1.0, 21)
    start = lay.branch_rest[others, :3, 3]
    pts = start[:, None] + s[None, :, None] * (tips[others] - start)[:, None]
    clear = tube.clearance(pts.reshape(-1, 3)).reshape(others.size, s.size)
    # Level-1 stems touch the bark at their base only; every other point is outside.
    on_trunk = np.isin(lay.parent[others], trunk) & _lateral(lay)[others]
    assert np.all(clear[on_trunk, 0] > -1e-9)
    assert np.all(clear[:, 1:] > 0.0)
    assert np.all(clear[~on_trunk, 0] > 0.0)


def test_bark_tapers_and_children_are_thinner():
    lay = tree(preset="cornus-walteri", rng=0)
    top = lay.top_ratio
    assert np.all((top > 0) & (top <= 1.0))
    chain = (lay.parent >= 0) & ~_lateral(lay)
    # A chain's next segment starts (about) as thick as its parent ends; forks thinner.
    p = lay.parent[chain]
    end = 0.5 * lay.branch_thickness[p] * top[p]
    assert np.all(0.5 * lay.branch_thickness[chain] <= end * (1 + 1e-9) + 1e-12)
    lat = _lateral(lay)
    assert np.all(lay.branch_thickness[lat] <= lay.branch_thickness[lay.parent[lat]] + 1e-12)


def test_same_seed_same_bytes_and_count_scales_twigs_only():
    a, b, c = tree(200, rng=9), tree(200, rng=9), tree(200, rng=10)
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert not np.array_equal(a.branch_rest, c.branch_rest)
    big = tree(20_000, rng=9)
    nb = int(np.sum(np.bincount(a.leaf_branch, minlength=a.parent.size) == 0))
    # Same structural branches, in the same order, more twigs on them.
    assert np.sum(np.bincount(big.leaf_branch, minlength=big.parent.size) == 0) == nb
    assert np.array_equal(a.branch_rest[:nb], big.branch_rest[:nb])
    assert big.n_leaves == 20_000 and a.n_leaves == 200


def test_grove_places_crowns_apart_with_their_own_seeds():
    lay = grove(6, n_leaves=60, rng=3)
    roots = np.flatnonzero(lay.parent < 0)
    assert roots.size == 6 and roots[0] == 0
    owner = np.searchsorted(roots, np.arange(lay.parent.size), side="right") - 1
    base = lay.branch_rest[roots, :3, 3]
    pts = np.concatenate([lay.branch_rest[:, :3, 3], _tips(lay)])
    who = np.concatenate([owner, owner])
    reach = np.array([np.max(np.hypot(*(pts[who == i] - base[i])[:, [0, 2]].T))
                      for i in range(6)])
    d = np.linalg.norm(base[:, None, [0, 2]] - base[None, :, [0, 2]], axis=-1)
    i, j = np.triu_indices(6, 1)
    assert np.all(d[i, j] >= reach[i] + reach[j])   # crowns do not overlap
    # Each tree its own draw: no two trees have the same shape.
    sizes = [np.sum(owner == k) for k in range(6)]
    shapes = [lay.branch_rest[owner == k, :3, 3] - base[k] for k in range(6)]
    assert all(sizes[a] != sizes[b] or not np.allclose(shapes[a], shapes[b])
               for a, b in zip(i, j, strict=True))
    assert np.array_equal(grove(6, n_leaves=60, rng=3).branch_rest, lay.branch_rest)


def test_grove_positions_are_kept():
    pos = [[0.0, 0.0], [7.5, -2.0], [-4.0, 6.0]]
    lay = grove(positions=pos, preset="columnar", n_leaves=24, rng=1)
    roots = np.flatnonzero(lay.parent < 0)
    assert np.array_equal(lay.branch_rest[roots][:, [0, 2], 3], np.array(pos))
    assert lay.n_leaves == 72


@pytest.mark.parametrize("call, param", [
    (lambda: tree(preset="oak"), "preset"),
    (lambda: tree(0), "n_leaves"),
    (lambda: grove(3, positions=[[0, 0]]), "positions"),
    (lambda: grove(positions=[[0, 0, 1]]), "positions"),
    (lambda: grove(0), "trees"),
    (lambda: tree(position=(np.nan, 0)), "position"),
])
def test_bad_arguments_name_the_parameter(call, param):
    with pytest.raises(MotionError) as e:
        call()
    assert e.value.param == param


def test_a_stem_sways_as_one_not_once_per_segment():
    lay = tree(60, preset="cornus-walteri", rng=0)
    length, thick, share, stem = lay.sway_share()
    assert np.allclose(np.bincount(stem, weights=share)[np.unique(stem)], 1.0)
    rig = build_rig(lay, wind=Wind.preset("gale"), rng=0)
    amp = rig.branches.amplitude[:, 0]
    # The trunk's 6 segments together turn by one stem's amplitude, largest at the base.
    trunk = np.flatnonzero(stem == 0)
    assert trunk.size == 6 and np.all(np.diff(amp[trunk]) < 0)
    one = np.minimum(0.35, 0.004 * Wind.preset("gale").strength * length[0] / thick[0])
    assert amp[trunk].sum() == pytest.approx(one, rel=1e-12)
    # ... and read one noise: the same channel and offset along a stem.
    for d in rig.branches.drives:
        assert np.all(d.index[trunk] == d.index[0]) and np.all(d.offset[trunk] == d.offset[0])


@pytest.mark.slow
def test_a_million_leaves_build_in_seconds_with_the_same_structure():
    import time

    t = time.perf_counter()
    lay = tree(1_000_000, rng=0)
    assert time.perf_counter() - t < 60  # a generous ceiling: a regression guard, not a timing
    assert lay.n_leaves == 1_000_000
    small = tree(100, rng=0)
    nb = int(np.sum(np.bincount(small.leaf_branch, minlength=small.parent.size) == 0))
    assert np.array_equal(small.branch_rest[:nb], lay.branch_rest[:nb])
