"""Keyframe maths: quaternion sign continuity, slerp, key reduction within its tolerance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafwind.errors import ExportError
from leafwind.export.keyframes import (
    quat_angle,
    quat_continuous,
    quat_slerp,
    reduce_keys,
    sample_linear,
)


def _random_walk_quats(rng, n, step):
    q = [np.array([0.0, 0.0, 0.0, 1.0])]
    for _ in range(n - 1):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        a = step * rng.uniform(0.2, 1.0)
        dq = np.r_[np.sin(a / 2) * axis, np.cos(a / 2)]
        x1, y1, z1, w1 = q[-1]
        x2, y2, z2, w2 = dq
        q.append(np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                           w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                           w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                           w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2]))
    return np.array(q)


def test_continuity_undoes_random_sign_flips():
    rng = np.random.default_rng(1)
    q = _random_walk_quats(rng, 200, 0.2)
    flipped = q * rng.choice([-1.0, 1.0], size=(200, 1))
    fixed = quat_continuous(flipped[None])[0]
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=1) > 0)
    np.testing.assert_allclose(np.abs(np.sum(fixed * q, axis=1)), 1.0, atol=1e-12)
    assert np.array_equal(fixed[0], flipped[0])


def test_slerp_is_constant_speed_and_ends_on_keys():
    a = np.array([0.0, 0.0, 0.0, 1.0])
    b = np.array([0.0, np.sin(0.6), 0.0, np.cos(0.6)])     # 1.2 rad about Y
    u = np.linspace(0.0, 1.0, 11)
    q = quat_slerp(a, b, u)
    np.testing.assert_allclose(q[0], a, atol=1e-15)
    np.testing.assert_allclose(q[-1], b, atol=1e-15)
    np.testing.assert_allclose(quat_angle(q, a), 1.2 * u, atol=1e-12)


def test_linear_data_reduces_to_its_ends():
    t = np.linspace(0.0, 2.0, 61)
    v = np.stack([3 * t - 1, 0.5 * t, np.full_like(t, 2.0)], -1)[None]
    keep = reduce_keys(t, v, 1e-9)[0]
    assert keep.tolist() == [0, 60]


def test_great_circle_rotation_reduces_to_its_ends():
    t = np.linspace(0.0, 1.0, 41)
    ang = 1.5 * t
    q = np.stack([np.zeros_like(t), np.sin(ang / 2), np.zeros_like(t), np.cos(ang / 2)], -1)
    assert reduce_keys(t, q[None], 1e-9, rotation=True)[0].tolist() == [0, 40]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tol=st.floats(1e-5, 0.3), n=st.integers(2, 80),
       rotation=st.booleans())
def test_every_dropped_key_is_reproduced_within_tol(seed, tol, n, rotation):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.1, n))
    if rotation:
        v = np.stack([_random_walk_quats(rng, n, 0.3) for _ in range(3)])
    else:
        v = np.cumsum(rng.normal(size=(3, n, 3)) * 0.05, axis=1)
    keeps = reduce_keys(t, v, [tol, 0.0, 10.0], rotation=rotation)
    for c, keep in enumerate(keeps):
        assert keep[0] == 0 and keep[-1] == n - 1 and np.all(np.diff(keep) > 0)
        got = sample_linear(t[keep], v[c, keep], t, rotation=rotation)
        err = quat_angle(got, v[c]) if rotation else np.abs(got - v[c]).max(axis=1)
        assert err.max() <= [tol, 0.0, 10.0][c] + 1e-12
    assert len(keeps[1]) == n    # tolerance 0 keeps what is not exactly reproduced


def test_reduce_keys_rejects_bad_input():
    with pytest.raises(ExportError, match="tolerance"):
        reduce_keys(np.arange(3.0), np.zeros((1, 3, 3)), -1.0)
    with pytest.raises(ExportError, match="shape"):
        reduce_keys(np.arange(3.0), np.zeros((3, 3)), 0.1)


def test_shared_keys_serve_every_channel_within_its_tolerance():
    """One key set for all channels: each channel, interpolated over the shared kept keys,
    stays within its own tolerance at every dropped key; and a calm channel alone would
    have kept fewer keys than the shared set."""
    from leafwind.export.keyframes import reduce_keys_shared, sample_linear

    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 2.0, 81)
    calm = np.stack([np.sin(t), 0.5 * t], -1)[None]                       # (1, T, 2)
    rough = np.cumsum(rng.normal(0, 1e-3, (3, t.size, 3)), axis=1)          # (3, T, 3)
    axis = np.array([0.0, 0.6, 0.8])
    ang = 0.5 * np.sin(3 * t)
    quats = np.concatenate([np.sin(ang / 2)[:, None] * axis, np.cos(ang / 2)[:, None]], -1)
    tracks = [(calm, 1e-3, False), (rough, np.array([1e-3, 2e-3, 5e-3]), False),
              (quats[None], 1e-4, True)]
    kept = reduce_keys_shared(t, tracks)
    assert kept[0] == 0 and kept[-1] == t.size - 1 and kept.size < t.size
    for values, tol, rotation in tracks:
        tol = np.broadcast_to(tol, (values.shape[0],))
        for c in range(values.shape[0]):
            got = sample_linear(t[kept], values[c, kept], t, rotation=rotation)
            if rotation:
                from leafwind.export.keyframes import quat_angle

                err = quat_angle(got, values[c]).max()
            else:
                err = np.abs(got - values[c]).max()
            assert err <= tol[c] * (1 + 1e-9)
    assert reduce_keys(t, calm, 1e-3)[0].size < kept.size
    with pytest.raises(ExportError, match="tolerance"):
        reduce_keys_shared(t, [(calm, -1.0, False)])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tol=st.sampled_from([0.0, 1e-5, 1e-4, 1e-3, 1e-2, 0.1,
                                                             10.0]),
       n=st.integers(2, 200), rotation=st.booleans())
def test_compiled_reduction_keeps_the_numpy_reference_keys(seed, tol, n, rotation):
    """The compiled greedy (the default with numba) keeps exactly the keys the numpy
    reference keeps, per channel and shared, on random walks of every roughness, NaN
    channels included (every key kept)."""
    from leafwind.export._key_kernels import get_key_kernels
    from leafwind.export.keyframes import reduce_keys_shared

    if get_key_kernels() is None:
        pytest.skip("numba unavailable or disabled")
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.1, n))
    if rotation:
        v = np.stack([_random_walk_quats(rng, n, step) for step in (0.001, 0.05, 0.5)])
    else:
        v = np.cumsum(rng.normal(size=(3, n, 3)) * [[[1e-4]], [[1e-2]], [[0.3]]], axis=1)
    v = np.concatenate([v, np.full((1, n, v.shape[2]), np.nan)])
    fast = reduce_keys(t, v, tol, rotation=rotation)
    ref = reduce_keys(t, v, tol, rotation=rotation, jit=False)
    assert [k.tolist() for k in fast] == [k.tolist() for k in ref]
    assert fast[-1].size == n                          # the NaN channel keeps every key
    tracks = [(v[:3], tol, rotation), (np.cumsum(rng.normal(size=(2, n, 3)), axis=1) * 1e-3,
                                       2 * tol, False)]
    assert (reduce_keys_shared(t, tracks).tolist()
            == reduce_keys_shared(t, tracks, jit=False).tolist())


def test_compiled_reduction_stops_segments_at_max_span_as_the_reference():
    """Past MAX_SPAN keys a segment ends whatever its error: linear data of 1,200 keys
    keeps the same keys every MAX_SPAN on both paths; rotations must be quaternions."""
    from leafwind.export.keyframes import MAX_SPAN

    t = np.arange(1200) / 30.0
    v = np.stack([t, 2 * t, -t], -1)[None] * [[[1.0]], [[0.5]]]
    fast = reduce_keys(t, v, 1e-9)
    ref = reduce_keys(t, v, 1e-9, jit=False)
    assert [k.tolist() for k in fast] == [k.tolist() for k in ref]
    assert fast[0].tolist() == [*range(0, 1199, MAX_SPAN), 1199]
    with pytest.raises(ExportError, match="quaternions"):
        reduce_keys(t[:5], np.zeros((1, 5, 3)), 0.1, rotation=True)
