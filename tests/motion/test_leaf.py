import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafwind.errors import LeafwindError, MotionError
from leafwind.motion import (
    ChannelSpec,
    LeafMotionParams,
    LeafSet,
    Wind,
    build_rig,
    canopy,
    leaf_local_transforms,
    mat_compose,
    mat_rotation_x,
    mat_rotation_y,
    mat_rotation_z,
    mat_translation,
    twig,
)

T = np.arange(0.0, 12.0, 1.0 / 30.0)


def canopy_motion(n=200, a=0.5, seed=0, **wind):
    rig = build_rig(canopy(n, rng=seed), LeafMotionParams(a=a), Wind(**wind), rng=seed)
    return rig, rig.motion(T)


def test_equations_hold_sample_by_sample():
    rig, m = canopy_motion()
    lv = rig.leaves
    nx, ny, nr = m.noise[:, 0], m.noise[:, 1], m.noise[:, 2]
    assert np.array_equal(m.angles[..., 0], lv.wx[:, None] * nx)                      # (9)
    assert np.array_equal(m.angles[..., 1], lv.wy[:, None] * ny)                      # (10)
    assert np.array_equal(m.displacement[..., 0], lv.dx[:, None] * nx)                # (11)
    assert np.array_equal(m.displacement[..., 1], lv.dy[:, None] * ny)                # (12)
    assert np.allclose(m.angles[..., 2],
                       lv.wr[:, None] * nr + lv.a[:, None] * m.angles[..., 0], atol=0)  # (13)


def test_bounds_finding_3():
    rig, m = canopy_motion(a=-0.8)
    lv = rig.leaves
    assert np.abs(m.noise).max() <= 1.0
    assert np.all(np.abs(m.angles[..., 0]) <= lv.wx[:, None])
    assert np.all(np.abs(m.angles[..., 1]) <= lv.wy[:, None])
    assert np.all(np.abs(m.displacement[..., 0]) <= lv.dx[:, None])
    assert np.all(np.abs(m.displacement[..., 1]) <= lv.dy[:, None])
    assert np.all(np.abs(m.angles[..., 2]) <= (lv.wr + np.abs(lv.a) * lv.wx)[:, None] + 1e-15)


def test_local_is_rigid_and_in_documented_order():
    _, m = canopy_motion(n=20)
    r = m.local[..., :3, :3]
    assert np.allclose(np.swapaxes(r, -1, -2) @ r, np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0)
    ax, ay, ar = m.angles[..., 0], m.angles[..., 1], m.angles[..., 2]
    disp = np.concatenate([m.displacement, np.zeros((*ax.shape, 1))], -1)
    expected = mat_compose(mat_translation(disp), mat_rotation_y(ay), mat_rotation_x(ax),
                           mat_rotation_z(ar))
    assert np.allclose(m.local, expected, atol=1e-12)


def test_single_leaf_reads_its_channels_exactly():
    p = LeafMotionParams()
    leaves = LeafSet.from_params(p)
    noise = leaves.noise(T)
    for k, ax in enumerate("xyr"):
        assert np.allclose(noise[0, k], getattr(p, ax).channel()(T))
    assert leaf_local_transforms(p, T).shape == (1, T.size, 4, 4)


def _corr(rig, m):
    x = m.angles[..., 0]
    r = m.angles[..., 2]
    c = [np.corrcoef(x[i], r[i])[0, 1] for i in range(x.shape[0])]
    return float(np.mean(c))


@pytest.mark.parametrize("sign", [1, -1])
def test_helix_coupling_correlation(sign):
    # Without gusts: the X and R gust channels are shared by every leaf, so their one
    # sample correlation (about 0.1 for some seeds, over this short window) would not
    # average out over the leaves and would hide what is tested, the coupling a.
    def corr(a):
        return _corr(*canopy_motion(n=40, a=a, gustiness=0.0))

    c0, c1, c2 = corr(0.0), corr(0.5 * sign), corr(2.0 * sign)
    assert abs(c0) < 0.15
    assert np.sign(c1) == sign and np.sign(c2) == sign
    assert abs(c2) > abs(c1) > abs(c0)


def _roughness(beta):
    spec = ChannelSpec(beta=beta, period=16.0, seed=5)
    p = LeafMotionParams(x=spec, y=spec, r=spec)
    m = LeafSet.from_params(p).evaluate(np.arange(0, 16.0, 1 / 32))
    a = m.angles[0, :, 0]
    return np.std(np.diff(a)) / np.std(a)


def test_larger_beta_is_smoother_finding_1():
    assert _roughness(2.6) < _roughness(2.0) < _roughness(1.4)


def test_same_seed_same_bytes():
    _, m1 = canopy_motion(n=50, seed=4)
    _, m2 = canopy_motion(n=50, seed=4)
    _, m3 = canopy_motion(n=50, seed=5)
    assert m1.local.tobytes() == m2.local.tobytes()
    assert m1.noise.tobytes() != m3.noise.tobytes()


def test_per_leaf_variation_ignores_position():
    # Same seed and leaf count, leaves moved elsewhere: same per-leaf parameters and, with
    # no gust travel, the same noise.
    w = Wind(gustiness=0.0)
    a = build_rig(twig(pairs=3, length=0.2), wind=w, rng=9)
    b = build_rig(twig(pairs=3, length=0.5, elevation=-0.3), wind=w, rng=9)
    for name in ("wx", "wy", "wr", "dx", "dy", "a"):
        assert np.array_equal(getattr(a.leaves, name), getattr(b.leaves, name))
    assert np.array_equal(a.leaves.noise(T), b.leaves.noise(T))
    # ...and the leaves do vary.
    assert np.unique(a.leaves.wx).size == a.leaves.n


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["wx", "wy", "wr", "dx", "dy", "a"]),
       st.one_of(st.floats(allow_nan=True), st.just(float("inf")), st.just(-1.0), st.just(99.0)))
def test_bad_params_raise(name, value):
    ok = {"wx": (0, np.pi), "wy": (0, np.pi), "wr": (0, np.pi), "dx": (0, np.inf),
          "dy": (0, np.inf), "a": (-10, 10)}[name]
    if np.isfinite(value) and ok[0] <= value <= ok[1]:
        return
    with pytest.raises(MotionError, match=name):
        LeafMotionParams(**{name: value})


@settings(max_examples=30, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_bad_channel_beta(beta):
    if 1 < beta < 3:
        return
    with pytest.raises(LeafwindError, match="beta"):
        ChannelSpec(beta=beta)
