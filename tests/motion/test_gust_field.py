"""The gust field (Taylor's frozen turbulence on a lattice across the wind): its
across-wind correlation is the documented R(r), along the wind it is the same gust delayed
by distance / speed, and every consumer reads the same field."""

import math

import numpy as np
import pytest

from leafwind.errors import MotionError
from leafwind.motion import ChannelDrive, Wind, build_rig, canopy
from leafwind.motion.wind import GUST_INTEGRAL, gust_correlation


def _across_points(a: np.ndarray, wind: Wind) -> np.ndarray:
    """Ground points (x, z) at across-wind coordinates ``a`` through the origin."""
    d = wind.unit_direction
    perp = np.array([d[2], -d[0]])  # (x, z) of up × direction
    return a[:, None] * perp[None, :]


def test_documented_correlation_function():
    length = 3.0
    spacing = length / GUST_INTEGRAL
    r = np.linspace(0.0, 3.0 * spacing, 601)
    rho = gust_correlation(r, length)
    assert rho[0] == pytest.approx(1.0)
    assert np.all(np.diff(rho) <= 1e-12)                              # falls with distance
    assert gust_correlation(spacing, length) == pytest.approx(math.pi / 4 - 0.5, abs=1e-4)
    assert np.all(rho[r >= 2 * spacing] == 0.0)                       # independent past 2
    assert np.trapezoid(rho, r) == pytest.approx(length, rel=1e-3)    # the integral scale
    assert np.all(gust_correlation(r, math.inf) == 1.0)


def test_across_wind_correlation_falls_as_documented():
    # Two points' gust input across the wind, many seeds and all three axes: the
    # per-pair correlation averaged over where the pairs sit between the nodes is R(r).
    length, step = 2.0, 0.2
    wind0 = Wind(gust_length=length, gustiness=1.0, direction=(1.0, 0.0, 0.4))
    pts = _across_points(np.arange(0.0, 14.0, step), wind0)
    times = np.arange(0.0, 32.0, 0.5)   # one loop of the gust channels
    lags = {0.4: 2, 1.0: 5, 2.0: 10, 3.0: 15, 6.0: 30}
    per_seed = {r: [] for r in lags}
    for seed in range(24):
        f = Wind(gust_length=length, gustiness=1.0, direction=(1.0, 0.0, 0.4),
                 seed=seed).field(pts, times)
        x = f - f.mean(axis=1, keepdims=True)
        for r, k in lags.items():
            num = (x[:-k] * x[k:]).sum(axis=1)
            den = np.sqrt((x[:-k] ** 2).sum(axis=1) * (x[k:] ** 2).sum(axis=1))
            per_seed[r].append((num, den))
    for r in lags:
        num = sum(n for n, _ in per_seed[r])
        den = sum(d for _, d in per_seed[r])
        got = float((num / den).mean())
        se = float(np.std([(n / d).mean() for n, d in per_seed[r]]) / np.sqrt(24))
        want = float(gust_correlation(r, length))
        # Sampling error only (the seeds' spread): four standard errors, at least 0.02.
        assert abs(got - want) < max(0.02, 4 * se), (r, got, want, se)
    assert float(gust_correlation(0.4, length)) > 0.9 > float(gust_correlation(3.0, length))


def test_infinite_length_is_one_gust_across_the_wind():
    wind = Wind(gust_length=math.inf, gustiness=0.5, direction=(0.3, 0.0, 1.0))
    pts = _across_points(np.linspace(-40.0, 40.0, 9), wind)
    f = wind.field(pts, np.linspace(0.0, 20.0, 50))
    np.testing.assert_allclose(f, np.broadcast_to(f[:1], f.shape), atol=1e-12)  # in phase
    assert np.abs(f).max() > 0.05


def test_along_wind_delay_is_distance_over_speed():
    speed, dist = 4.0, 10.0
    d = np.array([1.0, 0.0, 0.5]) / math.hypot(1.0, 0.5)
    wind = Wind(speed=speed, gustiness=1.0, direction=tuple(d), gust_length=3.0)
    base = np.array([0.7, 2.9])                         # off the lattice nodes
    pts = np.stack([base, base + dist * d[[0, 2]]])
    dt = 1 / 60
    times = np.arange(0.0, 64.0, dt)                     # two loops of the gust
    f = wind.field(pts, times)
    lags = np.arange(0, int(6.0 / dt))
    for k in range(3):
        up, down = f[0, :, k], f[1, :, k]
        cc = [np.corrcoef(up[: up.size - j], down[j:])[0, 1] for j in lags]
        lag = lags[int(np.argmax(cc))] * dt
        assert lag == pytest.approx(dist / speed, rel=0.1), (k, lag)
        assert max(cc) > 0.99                           # the same gust, only later


def test_leaves_read_the_field_and_sync_keeps_its_meaning():
    lay = canopy(80, rng=4)
    wind = Wind(gustiness=0.3, sync=1.0, gust_length=0.5)
    rig = build_rig(lay, wind=wind, rng=4)
    t = np.linspace(0.0, 12.0, 61)
    base = lay.leaf_rest[:, :3, 3]
    field = wind.field(base[:, [0, 2]], t)
    for k, drive in enumerate(rig.leaves.drives):
        assert len(drive.gust_lattice) > 1
        gust = drive.gust_weight * drive.gust_values(t)
        np.testing.assert_allclose(gust, field[:, :, k], atol=1e-15, rtol=0)
        # sync = 1: what is left after the gust is the one undelayed common channel.
        rest = drive(t) - gust
        np.testing.assert_allclose(rest, np.broadcast_to(rest[:1], rest.shape), atol=1e-12)
    assert np.ptp(field[:, :, 0], axis=0).max() > 0.05   # the gust differs across leaves
    noise = build_rig(lay, wind=Wind(gustiness=1.0, gust_length=0.3), rng=4).leaves.noise(t)
    assert np.abs(noise).max() <= 1.0


def test_field_is_deterministic_and_seeded():
    pts = np.array([[0.0, 0.0], [3.0, -7.5], [-12.0, 40.0]])
    t = np.linspace(0.0, 9.0, 31)
    a = Wind(seed=3, gust_length=2.0).field(pts, t)
    b = Wind(seed=3, gust_length=2.0).field(pts, t)
    assert a.tobytes() == b.tobytes()
    assert not np.allclose(a, Wind(seed=4, gust_length=2.0).field(pts, t))
    # The field does not depend on which other points are sampled with it.
    np.testing.assert_array_equal(Wind(seed=3, gust_length=2.0).field(pts[1:2], t), a[1:2])


def test_infinite_length_is_the_single_channel_gust():
    # gust_length = inf reproduces the single travelling channel, bit for bit.
    lay = canopy(40, rng=1)
    wind = Wind(gust_length=math.inf)
    rig = build_rig(lay, wind=wind, rng=1)
    t = np.linspace(0.0, 10.0, 21)
    for k, d in enumerate(rig.leaves.drives):
        old = ChannelDrive(d.bank, d.index, d.offset, gust=wind.gust_spec(k).channel(),
                           gust_weight=d.gust_weight, delay=d.delay)
        assert len(d.gust_lattice) == 1
        assert d(t).tobytes() == old(t).tobytes()


def test_gust_length_is_validated_and_scales_with_speed():
    for bad in (0.0, -1.0, math.nan, 1e7, "3", True):
        with pytest.raises(MotionError) as exc:
            Wind(gust_length=bad)
        assert exc.value.param == "gust_length"
    ls = [Wind.preset(p).correlation_length for p in ("calm", "breeze", "gale")]
    assert ls[0] < ls[1] < ls[2]
    assert 2.0 < ls[1] < 8.0                         # a few metres in a breeze
    assert Wind(gust_length=7.0).correlation_length == 7.0


def test_field_checks_its_input():
    w = Wind()
    for pts in (np.zeros((3, 3)), np.zeros(4), [[0.0, math.nan]]):
        with pytest.raises(MotionError) as exc:
            w.field(pts, [0.0])
        assert exc.value.param == "points"
    with pytest.raises(MotionError) as exc:
        w.field([[0.0, 0.0]], [[0.0]])
    assert exc.value.param == "times"
    assert not Wind(gustiness=0.0).field([[1.0, 2.0]], [0.0, 1.0]).any()


def test_scene_key_sets_the_length():
    from leafwind.errors import ConfigError
    from leafwind.scene import Scene, SceneConfig

    sc = Scene(SceneConfig()).with_(layout={"kind": "canopy", "count": 40})
    assert sc.wind.correlation_length == Wind.preset("gentle-breeze").correlation_length
    one = sc.with_(wind={"gust_length": math.inf})
    assert all(len(d.gust_lattice) == 1 for d in one.rig.leaves.drives)
    assert sc.with_(wind={"gust_length": 2.5}).wind.correlation_length == 2.5
    for bad in (-1.0, 0.0, math.nan, 2e6):
        with pytest.raises(ConfigError, match=r"wind\.gust_length"):
            sc.with_(wind={"gust_length": bad}).wind  # noqa: B018


def test_scene_check_names_the_gust_length(tmp_path, capsys):
    from leafwind.cli import main

    f = tmp_path / "s.toml"
    f.write_text("[wind]\ngust_length = 3.5\n")
    assert main(["scene", "check", str(f)]) == 0
    assert "(gusts 3.5 m across)" in capsys.readouterr().out
    f.write_text("[wind]\ngust_length = inf\n")
    assert main(["scene", "check", str(f)]) == 0
    assert "(one gust across the wind)" in capsys.readouterr().out
