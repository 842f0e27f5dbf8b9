"""SVG outlines against analytic references: arcs, Béziers, transforms, units, errors."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from leafwind.errors import GeometryError
from leafwind.geometry import polygon_area
from leafwind.geometry.outline import load_outline
from leafwind.geometry.svg import FLATNESS, parse_path, parse_transform, svg_outline

NS = "http://www.w3.org/2000/svg"


def _doc(body: str, attrs: str = "") -> str:
    return f'<svg xmlns="{NS}" {attrs}>{body}</svg>'


def _path(d: str, attrs: str = "") -> str:
    return _doc(f'<path d="{d}"/>', attrs)


def _seg_dist(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point of q (N, 2) to the closed polyline poly (K, 2)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    keep = np.any(a != b, axis=1)  # drop the closing repeat of the first point
    a, b = a[keep], b[keep]
    ab = b - a
    t = np.clip(np.einsum("nkj,kj->nk", q[:, None] - a, ab) / np.einsum("kj,kj->k", ab, ab),
                0, 1)
    return np.linalg.norm(q[:, None] - (a + t[..., None] * ab), axis=2).min(axis=1)


R, CX, CY = 3.0, 10.0, -20.0
ARC_ABS = (f"M {CX + R} {CY} A {R} {R} 0 0 1 {CX} {CY + R} A {R} {R} 0 0 1 {CX - R} {CY} "
           f"A {R} {R} 0 0 1 {CX} {CY - R} A {R} {R} 0 0 1 {CX + R} {CY} Z")
ARC_REL = f"m{CX + R},{CY}a{R},{R},0,0,1-{R},{R} {R} {R} 0 01-{R}-{R}a{R} {R} 0 0 1 {R}-{R}" \
          f" {R} {R} 0 0 1 {R} {R}z"  # implicit repeats, compact flags and signs


@pytest.mark.parametrize("d", [ARC_ABS, ARC_REL], ids=["absolute", "relative"])
def test_circle_of_four_arcs(d):
    p, unit = svg_outline(_path(d))
    assert unit is None
    tol = FLATNESS * math.hypot(2 * R, 2 * R)  # the bounding box's diagonal
    r = np.hypot(p[:, 0] - CX, p[:, 1] - CY)
    np.testing.assert_allclose(r, R, atol=1e-12)  # every point on the circle
    mid = (p + np.roll(p, -1, axis=0)) / 2
    sag = R - np.hypot(mid[:, 0] - CX, mid[:, 1] - CY)
    assert sag.max() <= tol * (1 + 1e-9) and sag.max() > 0.5 * tol  # to, not far under, tol
    area = abs(polygon_area(p))
    assert 0 < math.pi * R**2 - area <= 2 * math.pi * R * tol
    assert polygon_area(p) > 0  # sweep 1 in y-down is clockwise on screen: positive here


def _bezier(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    n = len(ctrl) - 1
    coef = [math.comb(n, k) * t**k * (1 - t) ** (n - k) for k in range(n + 1)]
    return sum(c[:, None] * ctrl[k] for k, c in enumerate(coef))


def test_circle_of_four_cubics_area():
    k = 4 / 3 * (math.sqrt(2) - 1) * R
    d = (f"M{R} 0C{R} {k} {k} {R} 0 {R}S{-R} {k} {-R} 0S{-k} {-R} 0 {-R}S{R} {-k} {R} 0Z")
    p, _ = svg_outline(_path(d))
    tol = FLATNESS * math.hypot(2 * R, 2 * R)
    # The exact area of the four-cubic curve (Green's theorem, Gauss-Legendre of degree 5
    # polynomials: exact), and of the circle it approximates.
    quads = [np.array([[R, 0], [R, k], [k, R], [0, R]]) @ np.array([[c, s], [-s, c]])
             for c, s in ((1, 0), (0, 1), (-1, 0), (0, -1))]
    x, w = np.polynomial.legendre.leggauss(8)
    t, w = (x + 1) / 2, w / 2
    exact = 0.0
    for q in quads:
        b = _bezier(q, t)
        db = 3 * _bezier(np.diff(q, axis=0), t)
        exact += 0.5 * float(np.sum(w * (b[:, 0] * db[:, 1] - b[:, 1] * db[:, 0])))
    area = polygon_area(p)
    perimeter = 2 * math.pi * R
    assert 0 <= exact - area <= perimeter * tol
    assert abs(area - math.pi * R**2) <= perimeter * tol + 3e-4 * R * perimeter  # + the
    # cubic approximation's own radial error, 2.7e-4 R


def test_quadratic_and_cubic_points_on_the_curve():
    # x is linear in t for both, so the curves are graphs y = f(x).
    q = np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]])  # y = 2x - x^2
    c = np.array([[0.0, 0.0], [1.0, 3.0], [2.0, -2.0], [3.0, 1.0]])
    for ctrl, cmd in ((q, "Q"), (c, "C")):
        d = f"M0 0 {cmd} " + " ".join(f"{x} {y}" for x, y in ctrl[1:]) + " Z"
        p, _ = svg_outline(_path(d))
        tol = FLATNESS * float(np.linalg.norm(np.ptp(ctrl, axis=0)))
        curve = p[np.argsort(p[:, 0])][: len(p) - 1]  # drop the closing point at x=0
        t = curve[:, 0] / ctrl[-1, 0]
        np.testing.assert_allclose(curve, _bezier(ctrl, t), atol=1e-12)
        dense = _bezier(ctrl, np.linspace(0, 1, 4001))
        dist = _seg_dist(dense, p)
        assert dist.max() <= tol and len(p) < 400
        assert dist.max() > 0.1 * tol  # not needlessly fine


LEAF_ABS = ("M 0 0 L 5 -2 H 10 V -10 C 20 -20 25 -40 15 -55 S 5 -75 0 -90 "
            "Q -10 -70 -12 -55 T -15 -30 A 10 8 30 0 0 -5 -5 Z")
LEAF_REL = "m0 0l5-2h5v-8c10-10 15-30 5-45s-10-20-15-35q-10 20-12 35t-3 25a10 8 30 0010 25z"
LEAF_SCI = ("M0,0,5,-2H1e1V-1E1C2e1-2e1,25-40,15-55S5-75,0-90Q-1e1-7e1-12-55T-15-30"
            "A10,8,30,0,0,-5-5z")


def test_relative_absolute_and_compact_forms_agree(tmp_path):
    outs = []
    for i, d in enumerate((LEAF_ABS, LEAF_REL, LEAF_SCI)):
        f = tmp_path / f"{i}.svg"
        f.write_text(_path(d))
        outs.append(load_outline(f, units="mm"))
    for o in outs[1:]:
        np.testing.assert_allclose(o, outs[0], atol=1e-15)
    assert outs[0][:, 1].max() == pytest.approx(0.090)  # the tip, tip up
    assert len(outs[0]) > 20  # the curves were flattened, not cut to their end points


def test_smooth_commands_reflect_control_points():
    s = parse_path("M0 0 C 1 1 2 1 3 0 S 5 -1 6 0 T 9 0")[0]
    assert s[1] == ("C", (3.0, 0.0), (4.0, -1.0), (5.0, -1.0), (6.0, 0.0))
    # T after a cubic has no quadratic control to reflect: it is the current point, so the
    # equal cubic's controls lie on the chord (a line).
    _, p0, c1, c2, p1 = s[2]
    assert p0 == (6.0, 0.0) and p1 == (9.0, 0.0) and np.allclose([c1, c2], [[6.0, 0.0], [7.0, 0.0]])
    q = parse_path("M0 0 Q 1 3 2 0 T 4 0")[0]
    np.testing.assert_allclose(q[1][2], (2 + 2 / 3 * 1, 0 + 2 / 3 * -3))  # reflected (3, -3)


@pytest.mark.parametrize("text, point, expected", [
    ("matrix(1 2 3 4 5 6)", (1, 1), (9, 12)),
    ("translate(3)", (1, 1), (4, 1)),
    ("translate(3,-2)", (1, 1), (4, -1)),
    ("scale(2)", (1, 3), (2, 6)),
    ("scale(2 -1)", (1, 3), (2, -3)),
    ("rotate(90)", (1, 0), (0, 1)),
    ("rotate(90 10 0)", (11, 0), (10, 1)),
    ("skewX(45)", (0, 2), (2, 2)),
    ("skewY(45)", (2, 0), (2, 2)),
    ("translate(10 0) scale(2)", (1, 1), (12, 2)),  # rightmost first
    ("scale(2),translate(10 0)", (1, 1), (22, 2)),
])
def test_transform_functions(text, point, expected):
    m = parse_transform(text)
    np.testing.assert_allclose((m @ [*point, 1.0])[:2], expected, atol=1e-12)


def test_transforms_of_path_and_groups():
    poly = "0,0 4,-1 5,-6 0,-9 -3,-5"
    pts = np.array([[float(v) for v in xy.split(",")] for xy in poly.split()])
    body = (f'<g transform="translate(7 -3)"><g transform="rotate(30)">'
            f'<polygon transform="scale(2 1) skewX(10)" points="{poly}"/></g></g>')
    p, _ = svg_outline(_doc(body))
    a, k = math.radians(30), math.tan(math.radians(10))
    m = (np.array([[1, 0, 7], [0, 1, -3], [0, 0, 1]])
         @ np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
         @ np.diag([2.0, 1.0, 1.0]) @ np.array([[1, k, 0], [0, 1, 0], [0, 0, 1]]))
    np.testing.assert_allclose(p, pts @ m[:2, :2].T + m[:2, 2], atol=1e-12)
    # A circle under a non-uniform transform is an ellipse of area pi r^2 |det|, flattened
    # in the final coordinates.
    body = f'<g transform="scale(3 1)"><path transform="rotate(20)" d="{ARC_ABS}"/></g>'
    e, _ = svg_outline(_doc(body))
    back = e @ np.linalg.inv(np.array([[3.0, 0], [0, 1]]) @ np.array(
        [[math.cos(math.radians(20)), -math.sin(math.radians(20))],
         [math.sin(math.radians(20)), math.cos(math.radians(20))]])).T
    np.testing.assert_allclose(np.hypot(back[:, 0] - CX, back[:, 1] - CY), R, atol=1e-12)
    diag = float(np.linalg.norm(np.ptp(e, axis=0)))
    perim = 2 * math.pi * math.sqrt((9 * R**2 + R**2) / 2)  # ≥ the ellipse's perimeter
    assert 0 < 3 * math.pi * R**2 - polygon_area(e) <= perim * FLATNESS * diag * 1.01


def test_viewbox_and_units(tmp_path):
    tri = "M 0 0 L 20 -10 L 0 -60 Z"  # 60 user units long
    for attrs, length in [
        ('width="80mm" height="40mm" viewBox="0 0 160 80"', 0.030),  # 0.5 mm per unit
        ('width="3in" height="3in" viewBox="0 0 300 300"', 0.6 * 0.0254),
        ('width="96px" height="96px" viewBox="0 0 96 96"', 60 * 0.0254 / 96),
        ('width="96px" height="96px"', 60 * 0.0254 / 96),  # no viewBox: a unit is a px
        ('width="4cm" height="10cm" viewBox="0 0 10 10"', 0.24),  # meet: the smaller scale
        ('width="100%" viewBox="0 0 10 10"', 60.0),  # no physical size: metres
    ]:
        f = tmp_path / "u.svg"
        f.write_text(_path(tri, attrs))
        o = load_outline(f)
        assert o[:, 1].max() == pytest.approx(length, rel=1e-12), attrs
    f.write_text(_path(tri, 'width="4cm" height="2cm" viewBox="0 0 40 10" '
                            'preserveAspectRatio="none"'))
    o = load_outline(f)
    assert (np.ptp(o[:, 1]), np.ptp(o[:, 0])) == pytest.approx((0.12, 0.02))
    assert load_outline(f, units="mm")[:, 1].max() == pytest.approx(0.060)  # units override


def test_largest_subpath_and_hidden_defs():
    body = ('<defs><path d="M0 0 L 1000 0 L 0 1000 Z"/></defs>'
            '<path d="M0 0 L10 0 L10 10 L0 10 Z M2 2 L3 2 L3 3 Z M 50 50 h 1 v 1 z"/>')
    p, _ = svg_outline(_doc(body))
    assert abs(polygon_area(p)) == pytest.approx(100.0)


@pytest.mark.parametrize("d, needles", [
    ("M0 0 L1 2 C 1 2 3", ["command 2 ('C')", "second control point y", "end of the data"]),
    ("M0 0 L 1 1 X 1 2", ["unknown path command 'X'", "character 11"]),
    ("M0 0 A1 1 0 2 0 3 3", ["command 1 ('A')", "large-arc-flag"]),
    ("M0 0 a1 1 0 0 1 2 2 3 3 0 0", ["command 2 ('a')", "sweep-flag"]),
    ("L 1 2", ["must start with a moveto", "character 0"]),
    ("M 0 0 Z 3 4", ["after command 'Z'"]),
    ("M 0 0 L 1,,2", ["command 1 ('L')"]),
    ("M 0 0 L 1e999 2", ["not finite"]),
])
def test_malformed_path_errors(tmp_path, d, needles):
    f = tmp_path / "bad.svg"
    f.write_text(_doc(f'<g><path id="leaf" d="{d}"/></g>'))
    with pytest.raises(GeometryError) as err:
        load_outline(f)
    msg = str(err.value)
    assert "bad.svg" in msg and "id='leaf'" in msg
    for n in needles:
        assert n in msg, msg


@pytest.mark.parametrize("body, needle", [
    ('<path transform="rotate(1 2)" d="M0 0 L1 0 L0 1Z"/>', "rotate() takes 1 or 3"),
    ('<path transform="spin(3)" d="M0 0 L1 0 L0 1Z"/>', "unknown transform 'spin'"),
    ('<path transform="scale(2" d="M0 0 L1 0 L0 1Z"/>', "malformed transform"),
    ('<polygon points="0,0 1,0 1"/>', "odd count"),
    ('<rect width="3" height="4"/>', "no <polygon>"),
])
def test_other_svg_errors(body, needle):
    with pytest.raises(GeometryError, match=re.escape(needle)):
        svg_outline(_doc(body))
