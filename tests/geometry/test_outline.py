from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafwind.errors import GeometryError
from leafwind.geometry import (
    default_leaf,
    load_outline,
    normalize_outline,
    polygon_area,
    resample_outline,
    simplify_outline,
)

SVG_NS = "http://www.w3.org/2000/svg"
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_shoelace_area_and_sign():
    assert polygon_area(SQUARE) == pytest.approx(1.0)
    assert polygon_area(SQUARE[::-1]) == pytest.approx(-1.0)
    tri = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0]])
    assert polygon_area(tri) == pytest.approx(6.0)


def test_normalize_makes_ccw_and_drops_repeats_and_collinear():
    messy = np.array(
        [[0, 0], [0, 1], [0, 1], [0.5, 1], [1, 1], [1, 0.5], [1, 0], [0.5, 0], [0, 0]],
        dtype=float,
    )  # clockwise, a repeated point, collinear midpoints, closing copy
    out = normalize_outline(messy)
    assert len(out) == 4
    assert polygon_area(out) == pytest.approx(1.0)
    assert {tuple(p) for p in out} == {tuple(p) for p in SQUARE}
    assert tuple(out[0]) == (0.0, 0.0)  # starts at the attachment


def _raises(points, *needles):
    with pytest.raises(GeometryError) as err:
        normalize_outline(points)
    for n in needles:
        assert n in str(err.value), str(err.value)
    return str(err.value)


def test_bad_outlines_name_the_indices():
    pts = SQUARE.copy()
    pts[2, 1] = np.nan
    _raises(pts, "non-finite", "[2]")
    _raises([[0, 0], [0, 0], [1, 1], [1, 1]], "at least 3 distinct", "[0, 2]")
    _raises([[0, 0], [1, 1], [2, 2], [3, 3]], "zero area", "collinear")
    # A bow tie: edge 0-1 crosses edge 2-3.
    msg = _raises([[0, 0], [1, 1], [1, 0], [0, 1]], "self-intersects")
    assert "point 0 to 1" in msg and "point 2 to 3" in msg
    # A spike folding back along itself at point 2.
    _raises([[0, 0], [2, 0], [3, 0], [2, 0.0], [2, 1], [0, 1]], "self-intersects")
    # Touching at a vertex (figure eight through point 0's twin).
    _raises([[0, 0], [1, -1], [2, 0], [1, 0], [1.5, 1], [0.5, 1], [1, 0]], "self-intersects")
    _raises(np.zeros((3, 3)), "shape (K, 2)")
    _raises("abc", "outline")


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 3)),
            st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 3)),
        ),
        max_size=8,
    )
)
def test_any_input_is_valid_or_a_geometry_error(points):
    try:
        out = normalize_outline(points)
    except GeometryError:
        return
    assert out.shape[1] == 2 and len(out) >= 3
    assert polygon_area(out) > 0
    assert np.all(np.isfinite(out))


def test_simplify_keeps_base_tip_and_tolerance():
    th = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    circle = np.column_stack([np.cos(th), 1 + np.sin(th)])
    simp = simplify_outline(normalize_outline(circle), 0.01)
    # Every original point lies within tolerance of the simplified polygon's edges.
    a, b = simp, np.roll(simp, -1, axis=0)
    d = b - a
    t = np.clip(np.einsum("pkj,kj->pk", circle[:, None, :] - a[None], d) / np.sum(d * d, 1), 0, 1)
    dist = np.linalg.norm(circle[:, None, :] - (a[None] + t[..., None] * d[None]), axis=2)
    assert dist.min(axis=1).max() <= 0.01 + 1e-12
    # A chord of a unit circle with sagitta 0.01 spans 2 acos(0.99) rad: at least that many.
    assert len(simp) >= int(np.ceil(2 * np.pi / (2 * np.arccos(0.99))))
    assert len(simp) < 40
    assert np.any(np.all(np.isclose(simp, [0.0, 0.0]), axis=1))
    assert np.any(np.all(np.isclose(simp, [0.0, 2.0]), axis=1))
    assert len(simplify_outline(normalize_outline(circle), max_points=10)) == 10


def test_resample_is_equally_spaced():
    out = resample_outline(SQUARE, 8)
    seg = np.linalg.norm(np.diff(np.vstack([out, out[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(seg, 0.5)


def test_default_leaf_within_the_papers_sizes():
    leaf = default_leaf()
    assert 40 <= len(leaf.outline) <= 120
    assert 0.06 <= leaf.lamina_length <= 0.13
    assert 0.03 <= leaf.lamina_width <= 0.09
    assert 0.02 <= leaf.petiole_length <= 0.065
    # Attachment at the origin, midrib along +v, tip on the midrib at the far end.
    o = leaf.outline
    assert np.min(np.linalg.norm(o, axis=1)) < 1e-9
    tip = o[np.argmax(o[:, 1])]
    assert abs(tip[0]) < 1e-3 and o[:, 1].min() > -1e-3
    # Broad-elliptic to broad-ovate: widest below or near the middle, width/length > 0.5.
    assert leaf.lamina_width / leaf.lamina_length > 0.5
    v_widest = o[np.argmax(np.abs(o[:, 0])), 1]
    assert v_widest < 0.55 * leaf.lamina_length
    # Acuminate: within the last 10 % of the length the lamina is under 20 % of its width.
    near_tip = o[o[:, 1] > 0.9 * leaf.lamina_length]
    assert np.ptp(near_tip[:, 0]) < 0.2 * leaf.lamina_width


def test_load_csv_json_svg(tmp_path):
    pts_cm = np.array([[0.0, 0.0], [3.0, 2.0], [0.0, 8.0], [-3.0, 2.0]])
    (tmp_path / "a.csv").write_text("u,v\n" + "\n".join(f"{u},{v}" for u, v in pts_cm))
    (tmp_path / "b.json").write_text(json.dumps({"units": "cm", "points": pts_cm.tolist()}))
    svg_pts = " ".join(f"{-u},{-v}" for u, v in pts_cm)
    (tmp_path / "c.svg").write_text(
        f'<svg xmlns="{SVG_NS}"><polygon points="{svg_pts}"/></svg>'
    )
    d = "M 0 0 L -3 -2 l 3 -6 L 3 -2 Z"
    (tmp_path / "d.svg").write_text(f'<svg xmlns="{SVG_NS}"><path d="{d}"/></svg>')
    expected = polygon_area(pts_cm) * 1e-4
    for name, kw in [("a.csv", {"units": "cm"}), ("b.json", {}), ("c.svg", {"units": "cm"}),
                     ("d.svg", {"units": "cm"})]:
        out = load_outline(tmp_path / name, **kw)
        assert polygon_area(out) == pytest.approx(expected, rel=1e-12), name
        assert out[:, 1].max() == pytest.approx(0.08), name
    assert polygon_area(load_outline(tmp_path / "a.csv", units="mm", scale=2.0)) == pytest.approx(
        polygon_area(pts_cm) * 4e-6
    )


def test_load_errors(tmp_path):
    (tmp_path / "bad.csv").write_text("0,0\n1,x\n")
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "bow.json").write_text(json.dumps([[0, 0], [1, 1], [1, 0], [0, 1]]))
    (tmp_path / "x.dat").write_text("")
    for name, needle in [("bad.csv", "line 2"), ("bad.json", "JSON"), ("bow.json", "point 0 to 1"),
                         ("x.dat", ".csv"), ("missing.csv", "cannot read")]:
        with pytest.raises(GeometryError) as err:
            load_outline(tmp_path / name)
        assert needle in str(err.value)
