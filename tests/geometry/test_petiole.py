from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafwind.errors import GeometryError
from leafwind.geometry import Mesh, bent_petiole_mesh, concatenate, petiole_mesh
from leafwind.geometry.mesh import face_normals


def test_matches_glu_cylinder_formulas():
    base, top, h, slices, stacks = 0.002, 0.001, 0.04, 7, 3
    m = petiole_mesh(base, top, h, slices, stacks)
    length = np.hypot(base - top, h)
    for j in range(stacks + 1):
        for i in range(slices + 1):
            k = j * (slices + 1) + i
            a = 2 * np.pi * (i % slices) / slices
            r = base - (base - top) * j / stacks
            np.testing.assert_allclose(
                m.positions[k], [r * np.sin(a), r * np.cos(a), j * h / stacks], atol=1e-9)
            np.testing.assert_allclose(
                m.normals[k],
                [h / length * np.sin(a), h / length * np.cos(a), (base - top) / length],
                atol=1e-7)
            # GL's (1 - i/slices, j/stacks), bottom-left origin, stored glTF top-left.
            np.testing.assert_allclose(m.uvs[k], [1 - i / slices, 1 - j / stacks], atol=1e-7)
    assert m.triangle_count == 2 * slices * stacks
    fn = face_normals(m.positions, m.indices)
    assert np.all(np.einsum("ij,ij->i", fn, m.normals[m.indices[:, 0]]) > 0)  # outward, ccw
    # Each slice is a planar isosceles trapezoid with parallel sides 2 r sin(pi / slices).
    half = np.pi / slices
    facet_h = np.hypot(h, (base - top) * np.cos(half))
    assert m.area() == pytest.approx(slices * (base + top) * np.sin(half) * facet_h, rel=1e-5)


def test_straight_bent_petiole_equals_the_cylinder():
    a = petiole_mesh(0.001, 0.0007, 0.03, 10, 4)
    b = bent_petiole_mesh([0, 0, 0.03], [0, 0, 1], base_radius=0.001, top_radius=0.0007,
                          slices=10, stacks=4)
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-9)
    np.testing.assert_allclose(b.normals, a.normals, atol=1e-6)
    np.testing.assert_array_equal(b.indices, a.indices)


unit = st.floats(-1, 1)


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(0.005, 0.05)),
    st.tuples(unit, unit, st.floats(0.2, 1)),
)
def test_bent_petiole_base_fixed_end_at_attachment(end, tangent):
    slices, stacks = 9, 6
    m = bent_petiole_mesh(end, tangent, base_radius=0.001, top_radius=0.0006, slices=slices,
                          stacks=stacks)
    rings = m.positions.astype(np.float64).reshape(stacks + 1, slices + 1, 3)[:, :-1]
    np.testing.assert_allclose(rings[0].mean(axis=0), [0, 0, 0], atol=1e-8)
    np.testing.assert_allclose(rings[-1].mean(axis=0), end, atol=1e-8)
    t = np.asarray(tangent) / np.linalg.norm(tangent)
    np.testing.assert_allclose((rings[-1] - end) @ t, 0, atol=1e-8)   # end ring ⟂ tangent
    np.testing.assert_allclose(rings[0][:, 2], 0, atol=1e-9)           # base ring in z = 0
    np.testing.assert_allclose(np.linalg.norm(rings[-1] - end, axis=1), 0.0006, rtol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1, rtol=1e-5)


@pytest.mark.parametrize("args", [(0, 0, 1), (-1, 1, 1), (1, 1, 0), (1, 1, 1, 2), (1, 1, np.inf)])
def test_bad_cylinder(args):
    with pytest.raises(GeometryError):
        petiole_mesh(*args)


def test_bad_bent():
    with pytest.raises(GeometryError, match="differ"):
        bent_petiole_mesh([0, 0, 0], [0, 0, 1], base_radius=1, top_radius=1)
    with pytest.raises(GeometryError, match="non-zero"):
        bent_petiole_mesh([0, 0, 1], [0, 0, 0], base_radius=1, top_radius=1)


def test_mesh_concatenate_bounds_and_validation():
    a = petiole_mesh(0.001, 0.001, 0.01, 4, 1)
    b = petiole_mesh(0.001, 0.001, 0.02, 4, 1)
    c = concatenate([a, b])
    assert c.vertex_count == a.vertex_count + b.vertex_count
    assert c.indices.dtype == np.uint32 and c.positions.dtype == np.float32
    np.testing.assert_array_equal(c.indices[a.triangle_count:], b.indices + a.vertex_count)
    np.testing.assert_allclose(c.bounds(), [[-0.001, -0.001, 0], [0.001, 0.001, 0.02]], atol=1e-7)
    with pytest.raises(GeometryError):
        Mesh(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 2)), [[0, 1, 3]])
    with pytest.raises(GeometryError):
        Mesh(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 2)), [[0, 1, 2]])
    assert not a.positions.flags.writeable
