import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafwind.errors import LeafwindError
from leafwind.motion import (
    mat_compose,
    mat_from_axis_angle,
    mat_from_quat,
    mat_inverse_rigid,
    mat_leaf_local,
    mat_rotation_x,
    mat_rotation_y,
    mat_rotation_z,
    mat_translation,
    quat_from_mat,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)


def rigid(m, atol=1e-12):
    r = m[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), r.shape)
    return (np.allclose(np.swapaxes(r, -1, -2) @ r, eye, atol=atol)
            and np.allclose(np.linalg.det(r), 1.0, atol=atol)
            and np.allclose(m[..., 3, :], [0, 0, 0, 1]))


def test_axis_rotations_are_right_handed():
    q = np.pi / 2
    assert np.allclose(mat_rotation_x(q)[:3, :3] @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(mat_rotation_y(q)[:3, :3] @ [0, 0, 1], [1, 0, 0])
    assert np.allclose(mat_rotation_z(q)[:3, :3] @ [1, 0, 0], [0, 1, 0])


def test_worked_example_from_conventions():
    m = mat_leaf_local([np.pi / 2, 0.0, np.pi / 2], [0.01, 0.0])
    assert np.allclose(m @ [0, 0, 1, 1], [0.01, -1, 0, 1])
    assert np.allclose(m[:3, :3] @ [1, 0, 0], [0, 0, 1])
    other = mat_rotation_z(np.pi / 2) @ mat_rotation_x(np.pi / 2)
    assert np.allclose(other[:3, :3] @ [1, 0, 0], [0, 1, 0])


@settings(max_examples=60, deadline=None)
@given(angles, angles, angles, st.floats(-1, 1), st.floats(-1, 1))
def test_leaf_local_is_documented_product(tx, ty, tr, sx, sy):
    m = mat_leaf_local([tx, ty, tr], [sx, sy])
    expected = mat_compose(mat_translation([sx, sy, 0.0]), mat_rotation_y(ty),
                           mat_rotation_x(tx), mat_rotation_z(tr))
    assert np.allclose(m, expected, atol=1e-12)
    assert rigid(m)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), angles)
def test_axis_angle_quat_roundtrip(axis, angle):
    if np.linalg.norm(axis) < 1e-3:
        axis = [0.0, 0.0, 1.0]
    m = mat_from_axis_angle(axis, angle)
    assert rigid(m)
    q = quat_from_mat(m)
    assert np.isclose(np.linalg.norm(q), 1.0)
    assert np.allclose(mat_from_quat(q), m, atol=1e-9)
    u = np.asarray(axis) / np.linalg.norm(axis)
    assert np.allclose(m[:3, :3] @ u, u, atol=1e-12)


def test_quat_is_xyzw():
    q = quat_from_mat(mat_rotation_z(np.pi / 2))
    assert np.allclose(q, [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])


def test_inverse_rigid_batched():
    rng = np.random.default_rng(0)
    m = mat_compose(mat_translation(rng.normal(size=(5, 3))),
                    mat_from_axis_angle(rng.normal(size=(5, 3)), rng.normal(size=5)))
    assert np.allclose(mat_inverse_rigid(m) @ m, np.eye(4), atol=1e-12)


def test_bad_shapes_raise_leafwind_error():
    with pytest.raises(LeafwindError, match="angles"):
        mat_leaf_local(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(LeafwindError, match="offset"):
        mat_translation([1.0, 2.0])
