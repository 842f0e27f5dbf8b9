from __future__ import annotations

import numpy as np
import pytest

from leafwind.errors import GeometryError
from leafwind.geometry import (
    default_outline,
    lamina_mesh,
    lamina_triangulation,
    normalize_outline,
    polygon_area,
)
from leafwind.geometry.mesh import face_normals

from .conftest import OUTLINES, point_in_polygon


def _tri_areas(p, t):
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("detail", [0, 6])
def test_triangulation_tiles_the_outline(named_outline, reverse, detail):
    _name, pts = named_outline
    given = pts[::-1] if reverse else pts
    given = np.insert(given, [5, 5, 17], given[[5, 5, 17]], axis=0)  # duplicate points
    ring = normalize_outline(given)
    p, t = lamina_triangulation(ring, detail=detail)
    areas = _tri_areas(p, t)
    true_area = abs(polygon_area(pts))
    assert abs(areas.sum() - true_area) <= 1e-9 * true_area
    assert np.all(areas > 1e-12 * true_area), "degenerate triangle"
    # Every triangle is inside: its centroid is, and the areas (all positive) add up.
    assert np.all(point_in_polygon(p[t].mean(axis=1), pts))
    if detail == 0:
        assert len(t) == len(ring) - 2
    # Conforming: every edge is used by two triangles (opposite directions) or is on the
    # outline, and the outline edges add up to the perimeter.
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = e[counts[inv.ravel()] == 1]
    assert counts.max() == 2
    perim = np.linalg.norm(np.diff(np.vstack([ring, ring[:1]]), axis=0), axis=1).sum()
    blen = np.linalg.norm(p[boundary[:, 1]] - p[boundary[:, 0]], axis=1).sum()
    assert blen == pytest.approx(perim, rel=1e-9)


def test_detail_adds_interior_vertices_on_a_square_grid():
    o = default_outline()
    p, t = lamina_triangulation(o, detail=10)
    h = np.ptp(o[:, 1]) / 10
    interior = p[len(o):]
    on_grid = np.isclose(interior / h, np.round(interior / h), atol=1e-9)
    assert np.all(on_grid.any(axis=1))  # every added point is on a grid line
    corners = interior[on_grid.all(axis=1)]
    # Every grid corner strictly inside the outline is a vertex.
    gu = h * np.arange(-5, 6)
    gv = h * np.arange(0, 11)
    grid = np.array([(a, b) for a in gu for b in gv])
    inside = grid[point_in_polygon(grid, o)]
    assert len(corners) >= len(inside)
    # Each triangle stays in one cell: its vertices span at most one cell.
    tri = p[t]
    assert np.all(np.ptp(tri, axis=1) <= h * (1 + 1e-9))


def test_mesh_sides_normals_winding_and_uvs():
    o = default_outline()
    m = lamina_mesh(o, petiole_length=0.03, detail=5)
    n = m.vertex_count // 2
    assert np.allclose(m.normals[:n], [0, 1, 0]) and np.allclose(m.normals[n:], [0, -1, 0])
    fn = face_normals(m.positions, m.indices)
    vn = m.normals[m.indices[:, 0]]
    assert np.all(np.einsum("ij,ij->i", fn, vn) > 0)  # ccw seen from the normal's side
    assert np.all((m.uvs >= 0) & (m.uvs <= 1))
    # Outline point (u, v) sits at (u, 0, petiole_length + v).
    np.testing.assert_allclose(m.positions[: len(o)], np.column_stack(
        [o[:, 0], np.zeros(len(o)), 0.03 + o[:, 1]]), atol=1e-7)
    assert m.area() == pytest.approx(2 * polygon_area(o), rel=1e-6)
    # Texture frame: upper side seen tip-up, so +X runs to the image's left (s decreasing).
    right = np.argmax(o[:, 0])
    tip = np.argmax(o[:, 1])
    assert m.uvs[right, 0] == pytest.approx(0.0, abs=1e-6)
    assert m.uvs[tip, 1] == pytest.approx(0.0, abs=1e-6)


def test_fold_and_curl():
    o = default_outline()
    phi = 0.4
    m = lamina_mesh(o, fold=phi, sides="upper")
    fn = face_normals(m.positions, m.indices)
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    cx = m.positions[m.indices].mean(axis=1)[:, 0]
    expect_pos = np.array([-np.sin(phi), np.cos(phi), 0.0])
    expect_neg = np.array([np.sin(phi), np.cos(phi), 0.0])
    np.testing.assert_allclose(fn[cx > 0], np.tile(expect_pos, (np.sum(cx > 0), 1)), atol=1e-5)
    np.testing.assert_allclose(fn[cx < 0], np.tile(expect_neg, (np.sum(cx < 0), 1)), atol=1e-5)

    curl = 1.2
    m = lamina_mesh(o, curl=curl, detail=8, petiole_length=0.02, sides="upper")
    length = np.ptp(o[:, 1])
    r = length / curl
    # Every vertex lies on the cylinder of radius L / curl about the axis x, y = r, z = 0.02.
    p = m.positions.astype(np.float64)
    np.testing.assert_allclose(np.hypot(p[:, 1] - r, p[:, 2] - 0.02), r, rtol=1e-5)
    # Bent, not stretched: every edge's chord is at most its flat length, and only shorter
    # by the chord-arc difference 2 r sin(l / 2r) for its length l along the midrib.
    p2, t2 = lamina_triangulation(o, detail=8)
    t3 = m.indices[:, ::-1]  # the upper side is wound the other way
    assert np.array_equal(t3, t2)
    for a, b in [(0, 1), (1, 2), (2, 0)]:
        flat = np.linalg.norm(p2[t2[:, a]] - p2[t2[:, b]], axis=1)
        chord = np.linalg.norm(p[t3[:, a]] - p[t3[:, b]], axis=1)
        dv = np.abs(p2[t2[:, a], 1] - p2[t2[:, b], 1])
        arc_short = dv - 2 * r * np.sin(dv / (2 * r))
        assert np.all(chord <= flat + 1e-7)
        assert np.all(chord >= flat - arc_short - 1e-7)
    tip = p[np.argmax(o[:, 1])]
    assert tip[1] > 0  # curls towards the upper side


def test_level_of_detail():
    o = default_outline()
    for cap in (2, 5, 8):
        m = lamina_mesh(o, max_triangles=cap, sides="upper")
        assert 1 <= m.triangle_count <= cap
    m8 = lamina_mesh(o, max_triangles=8, sides="upper")
    assert m8.area() > 0.85 * polygon_area(o)
    assert lamina_mesh(o, max_triangles=8).triangle_count <= 8
    assert lamina_mesh(o, max_triangles=8, fold=0.3, sides="upper").triangle_count <= 8


@pytest.mark.parametrize(
    "kw", [{"detail": -1}, {"fold": 2.0}, {"curl": np.nan}, {"sides": "top"},
           {"max_triangles": 0}, {"max_triangles": 8, "detail": 3}, {"petiole_length": -1}],
)
def test_bad_parameters(kw):
    with pytest.raises(GeometryError):
        lamina_mesh(OUTLINES["convex"], **kw)


def _flippable_edges(p, t, fixed_line=None):
    """Interior edges whose opposite vertex is strictly inside the circumcircle across them
    (exact rational arithmetic), optionally ignoring edges along the grid lines."""
    from fractions import Fraction

    e = np.concatenate([t[:, [1, 2]], t[:, [2, 0]], t[:, [0, 1]]])
    opp = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    lookup = {(int(a), int(b)): int(o) for (a, b), o in zip(e, opp, strict=True)}
    bad = []
    for (a, b), c in lookup.items():
        d = lookup.get((b, a))
        if d is None or a > b or (fixed_line is not None and fixed_line(p[a], p[b])):
            continue
        # Triangle (c, a, b) is ccw; is d inside its circumcircle?
        rows = []
        for v in (c, a, b):
            x = Fraction(float(p[v, 0])) - Fraction(float(p[d, 0]))
            y = Fraction(float(p[v, 1])) - Fraction(float(p[d, 1]))
            rows.append((x, y, x * x + y * y))
        (a1, a2, a3), (b1, b2, b3), (c1, c2, c3) = rows
        det = a1 * (b2 * c3 - b3 * c2) - a2 * (b1 * c3 - b3 * c1) + a3 * (b1 * c2 - b2 * c1)
        if det > 0:
            bad.append((a, b))
    return bad


def _min_angle(p, t):
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]

    def ang(x, y, z):
        u, v = y - x, z - x
        return np.arctan2(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]), (u * v).sum(axis=1))

    return np.degrees(np.concatenate([ang(a, b, c), ang(b, c, a), ang(c, a, b)]))


@pytest.mark.parametrize("name", sorted(OUTLINES))
def test_outline_triangulation_is_constrained_delaunay(name):
    ring = normalize_outline(OUTLINES[name])
    p, t = lamina_triangulation(ring)
    assert _flippable_edges(p, t) == []


def test_default_leaf_is_constrained_delaunay_and_better_shaped_than_earcut():
    import mapbox_earcut

    o = default_outline()
    p, t = lamina_triangulation(o)
    assert _flippable_edges(p, t) == []
    raw = np.asarray(mapbox_earcut.triangulate_float64(
        o - o.mean(axis=0), np.array([len(o)], dtype=np.uint32)), dtype=np.int64).reshape(-1, 3)
    from leafwind.geometry.lamina import _orient_ccw

    assert _flippable_edges(o, _orient_ccw(o, raw)), "earcut's fan should not be Delaunay"
    before, after = _min_angle(o, raw), _min_angle(p, t)
    assert after.min() > 10 * before.min() and after.min() > 4.0
    assert np.median(after) > np.median(before)
    assert np.mean(after < 10) < np.mean(before < 10)


@pytest.mark.parametrize("detail", [5, 10])
def test_refined_triangulation_is_delaunay_within_cells(detail):
    o = default_outline()
    p, t = lamina_triangulation(o, detail=detail)
    h = np.ptp(o[:, 1]) / detail

    def on_one_grid_line(a, b):  # grid-line edges stay: the cells' sides
        g = np.abs(np.array([a, b]) / h - np.round(np.array([a, b]) / h)) <= 1e-9 / h
        same = np.round(a / h) == np.round(b / h)
        return bool(np.any(g.all(axis=0) & same))

    assert _flippable_edges(p, t, on_one_grid_line) == []
    assert _min_angle(p, t).min() > 0.5


def test_compiled_and_interpreted_flips_agree():
    import mapbox_earcut

    from leafwind.geometry import _cdt
    from leafwind.geometry.lamina import _orient_ccw

    ring = normalize_outline(OUTLINES["lobed"])
    raw = np.asarray(mapbox_earcut.triangulate_float64(
        ring - ring.mean(axis=0), np.array([len(ring)], dtype=np.uint32)), dtype=np.int64)
    raw = _orient_ccw(ring - ring.mean(axis=0), raw.reshape(-1, 3))
    assert _cdt.have_jit(), "numba is a dependency: the compiled path must be in use"
    a = _cdt.delaunay_flip(ring, raw, jit=True)
    b = _cdt.delaunay_flip(ring, raw, jit=False)
    np.testing.assert_array_equal(a, b)


def test_exact_predicates_on_cocircular_and_collinear_points():
    from leafwind.geometry._cdt import incircle, orient2d

    # The corners of a grid cell are exactly cocircular; the float determinant is not 0.
    h = 0.1
    assert incircle([0, 0], [h, 0], [h, h], [0, h]) == 0.0
    assert incircle([0, 0], [1, 0], [0, 1], [0.3, 0.3]) > 0
    assert incircle([0, 0], [1, 0], [0, 1], [1.0, 1.0 + 1e-15]) < 0
    assert orient2d([0.1, 0.1], [0.2, 0.2], [0.3, 0.3]) == 0.0
    assert orient2d([0, 0], [1, 0], [0.5, 1e-300]) > 0
