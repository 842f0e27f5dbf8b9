"""Channel seeds in multi-leaf rigs, and looping rigs (``build_rig(loop=duration)``)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from leafwind.errors import MotionError
from leafwind.motion import LeafMotionParams, Wind, build_rig, canopy, single_leaf, twig
from leafwind.motion.wind import bank_seed, loop_period

T = np.arange(0.0, 6.0, 1 / 30)


def _with_seed(axis: str, seed: int) -> LeafMotionParams:
    base = LeafMotionParams()
    return replace(base, **{axis: replace(getattr(base, axis), seed=seed)})


@pytest.mark.parametrize("layout", [lambda: twig(pairs=3, rng=4), lambda: canopy(200, rng=4)])
def test_channel_seed_changes_only_its_axis(layout):
    lay = layout()
    wind = Wind.preset("breeze", sync=0.3)
    a = build_rig(lay, LeafMotionParams(), wind, rng=4)
    b = build_rig(lay, _with_seed("x", 77), wind, rng=4)
    na, nb = a.leaves.noise(T), b.leaves.noise(T)
    # X noise of (nearly) every leaf differs, by a lot, not by rounding.
    diff = np.abs(na[:, 0] - nb[:, 0]).max(axis=1)
    assert np.mean(diff > 0.05) > 0.9
    # Nothing else moves: Y, R noise, amplitudes, offsets, branches, attachments.
    assert np.array_equal(na[:, 1:], nb[:, 1:])
    for k in ("wx", "wy", "wr", "dx", "dy", "a"):
        assert np.array_equal(getattr(a.leaves, k), getattr(b.leaves, k))
    for da, db in zip(a.leaves.drives, b.leaves.drives, strict=True):
        assert np.array_equal(da.offset, db.offset) and np.array_equal(da.index, db.index)
    assert np.array_equal(a.branches.poses(T), b.branches.poses(T))
    assert np.array_equal(a.attachment, b.attachment)


def test_bank_seeds_come_from_scene_seed_channel_seed_axis_and_index():
    lay = canopy(100, rng=1)
    rig = build_rig(lay, rng=5)
    seeds = [[ch.seed for ch in d.bank] for d in rig.leaves.drives]
    p = LeafMotionParams()
    assert seeds == [[bank_seed(5, getattr(p, ax).seed, i, j) for j in range(len(s))]
                     for i, (ax, s) in enumerate(zip("xyr", seeds, strict=True))]
    flat = [s for row in seeds for s in row]
    assert len(set(flat)) == len(flat)  # every bank channel its own realisation
    other = [ch.seed for d in build_rig(lay, rng=6).leaves.drives for ch in d.bank]
    assert not set(flat) & set(other)  # the scene seed still matters


def test_same_seeds_same_bytes():
    lay = canopy(150, rng=2)
    p = _with_seed("r", 9)
    a = build_rig(lay, p, rng=2).poses(T)
    b = build_rig(lay, p, rng=2).poses(T)
    assert a.world.tobytes() == b.world.tobytes() and a.noise.tobytes() == b.noise.tobytes()


def test_single_leaf_reads_its_channels_exactly():
    p = _with_seed("y", 41)
    rig = build_rig(single_leaf(), p)
    assert [d.bank[0].seed for d in rig.leaves.drives] == [p.x.seed, 41, p.r.seed]


@pytest.mark.parametrize("period, duration, want", [
    (6.0, 10.0, 5.0), (8.0, 10.0, 10.0), (5.0, 10.0, 5.0), (32.0, 10.0, 10.0),
    (12.0, 10.0, 10.0), (4.0, 10.0, 10 / 3), (0.3, 1.0, 1 / 3), (7.0, 7.3, 7.3),
])
def test_loop_period_is_the_nearest_whole_divisor(period, duration, want):
    got = loop_period(period, duration)
    assert got == pytest.approx(want, rel=1e-15)
    m = duration / got
    assert abs(m - round(m)) < 1e-12 and round(m) >= 1
    # No other whole number of cycles is closer to the period.
    for k in range(1, 60):
        assert abs(duration / k - period) >= abs(got - period) - 1e-12


LAYOUTS = {"single": single_leaf, "twig": lambda: twig(pairs=3, rng=0),
           "canopy": lambda: canopy(120, rng=0)}


@pytest.mark.parametrize("name", list(LAYOUTS))
@pytest.mark.parametrize("duration", [10.0, 7.3])
def test_looping_rig_repeats_after_the_duration(name, duration):
    wind = Wind.preset("fresh-breeze", sync=0.4)  # gust, sync and a wind-scaled period
    rig = build_rig(LAYOUTS[name](), wind=wind, rng=0, loop=duration)
    drives = list(rig.leaves.drives) + list(rig.branches.drives)
    periods = {ch.period for d in drives for ch in (*d.bank, *d.gust_lattice, d.common) if ch}
    for p in periods:
        assert abs(duration / p - round(duration / p)) < 1e-12
    t = np.linspace(0.0, duration, 97) + 0.013
    a, b = rig.poses(t), rig.poses(t + duration)
    for k in ("world", "branch", "local", "noise"):
        assert np.abs(getattr(a, k) - getattr(b, k)).max() <= 1e-12, k
    # The fast pose update loops too.
    assert np.abs(rig.world(t) - rig.world(t + duration)).max() <= 1e-9
    # And it moves: a loop of a still scene would prove nothing.
    assert np.ptp(a.noise, axis=-1).min() > 0.05


def test_no_loop_keeps_the_periods():
    rig = build_rig(single_leaf())
    p = LeafMotionParams()
    assert [d.bank[0].period for d in rig.leaves.drives] == [p.x.period, p.y.period, p.r.period]
    t = np.array([0.3])
    assert not np.allclose(rig.poses(t).noise, rig.poses(t + 10.0).noise)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_loop_must_be_a_positive_duration(bad):
    with pytest.raises(MotionError, match="loop"):
        build_rig(single_leaf(), loop=bad)
