"""SVG outlines: the path grammar, transforms, viewBox sizing and curve flattening.

:func:`svg_outline` reads the first ``<path>``, ``<polygon>`` or ``<polyline>`` of an SVG
document (in document order, skipping ``<defs>`` and other non-rendered containers) and
returns its points in the root's user coordinates, with the ``transform`` of the element
and of every enclosing group applied, plus the size of one user unit in metres when the
document states a physical size.

Path data follows the SVG 1.1 grammar (section 8.3): all commands ``M L H V C S Q T A Z``
in absolute and relative form, implicit repeated commands (pairs after a moveto are
linetos), compact numbers (``1e-3``, ``.5.5`` = 0.5 0.5, ``-1-2`` = -1 -2) and compact arc
flags (``a1 1 0 00 2 2``). Curves are flattened after the transform, so the chordal error
is measured in the drawing's final coordinates:

- cubic and quadratic Béziers (quadratics are raised to cubics exactly) by adaptive de
  Casteljau subdivision, until every control point lies within the tolerance of its
  chord; the curve lies in the control points' convex hull, so it is then within the
  tolerance of the chord;
- elliptical arcs by the endpoint-to-centre conversion of the SVG 1.1 implementation
  notes (F.6.5, with the out-of-range radii correction of F.6.6), then uniform steps in
  the ellipse's parameter so that the sagitta ``σ_max (1 − cos(Δ/2))`` of each chord is
  within the tolerance (``σ_max`` the larger semi-axis of the transformed ellipse).

The tolerance is :data:`FLATNESS` (1e-4) times the diagonal of the subpath's bounding box
(of its end and control points): 10 µm on a 7 cm leaf, far below a traced margin's detail.
A path with several subpaths (a trace with holes) gives its largest one by area.

The document is walked without recursion, so any depth of nested groups reads; numbers
whose arithmetic overflows (an arc of radius 1e-300 beside one of 1, a transform of
1e300) raise :class:`~leafwind.errors.GeometryError` naming the element, never a
floating-point exception or warning.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np
from numpy.typing import NDArray

from leafwind._budget import OUTLINE_MAX_POINTS
from leafwind.errors import GeometryError

__all__ = ["ATTACHMENT_ID", "FLATNESS", "parse_path", "parse_transform", "svg_attachment",
           "svg_outline"]

#: Chordal tolerance of the flattening, relative to the subpath's bounding-box diagonal.
FLATNESS = 1e-4

#: The ``id`` of the ``<circle>`` or ``<ellipse>`` whose centre marks the petiole
#: attachment (see :func:`svg_attachment`).
ATTACHMENT_ID = "attachment"

#: Absolute CSS length units, in metres (px at 96 per inch).
_LENGTH_UNITS = {
    "px": 0.0254 / 96, "pt": 0.0254 / 72, "pc": 0.0254 / 6,
    "mm": 0.001, "cm": 0.01, "in": 0.0254, "q": 0.00025,
}
_NUM_RE = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_WSP = " \t\r\n\f"
_ARGS = {"M": 2, "L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7, "Z": 0}
_SKIP = {"defs", "clipPath", "mask", "marker", "pattern", "symbol", "metadata", "title",
         "desc", "style", "script", "linearGradient", "radialGradient", "filter"}
_MAX_DEPTH = 18  # subdivision depth: 2**18 pieces per curve at most
_MAX_ARC_STEPS = 1 << 16  # chords per arc at most (a huge, thin ellipse asks for more)


# ---------------------------------------------------------------------- scanning
class _Scanner:
    """Numbers and flags of a path-data or points string, with positions for errors."""

    def __init__(self, text: str, where: str) -> None:
        self.s, self.i, self.where = text, 0, where

    def skip(self, comma: bool = True) -> None:
        s, i = self.s, self.i
        while i < len(s) and s[i] in _WSP:
            i += 1
        if comma and i < len(s) and s[i] == ",":
            i += 1
            while i < len(s) and s[i] in _WSP:
                i += 1
        self.i = i

    def at_end(self) -> bool:
        self.skip(comma=False)
        return self.i >= len(self.s)

    def peek_number(self) -> bool:
        self.skip()
        return bool(_NUM_RE.match(self.s, self.i))

    def number(self, what: str) -> float:
        self.skip()
        m = _NUM_RE.match(self.s, self.i)
        if not m:
            raise self.error(f"expected {what}")
        self.i = m.end()
        value = float(m.group())
        if not math.isfinite(value):
            raise self.error(f"{what} is not finite ({m.group()!r})")
        return value

    def flag(self, what: str) -> bool:
        self.skip()
        if self.i < len(self.s) and self.s[self.i] in "01":
            self.i += 1
            return self.s[self.i - 1] == "1"
        raise self.error(f"expected {what} (0 or 1)")

    def error(self, message: str) -> GeometryError:
        got = self.s[self.i:self.i + 12]
        found = f"found {got!r}" if got else "found the end of the data"
        return GeometryError(f"{self.where}: {message} at character {self.i}, {found}")


# ------------------------------------------------------------------ path grammar
def parse_path(d: str, where: str = "path") -> list[list[tuple]]:
    """Parse SVG path data into subpaths of absolute segments (untransformed).

    Each subpath is a list of segments ``("L", p0, p1)``, ``("C", p0, c1, c2, p1)`` or
    ``("A", p0, rx, ry, phi_deg, large_arc, sweep, p1)``, points as ``(x, y)`` tuples;
    quadratics are returned as the equal cubics. Every subpath is closed (a final line
    back to its start is added when the data does not end there).

    Raises
    ------
    GeometryError
        Naming ``where``, the command's index (0-based, counting implicit repeats) and
        letter, and the character offset.
    """
    sc = _Scanner(d, where)
    subpaths: list[list[tuple]] = []
    seg: list[tuple] = []
    cur = start = (0.0, 0.0)
    prev_ctrl: tuple[float, float] | None = None  # last cubic/quadratic control point
    prev_kind = "M"
    cmd = ""
    index = -1
    while not sc.at_end():
        ch, at = sc.s[sc.i], sc.i
        if ch.isalpha():
            if ch.upper() not in _ARGS:
                raise sc.error(f"unknown path command {ch!r}")
            cmd = ch
            sc.i += 1
        elif not cmd:
            raise sc.error("path data must start with a moveto (M or m)")
        elif cmd in "Zz" or not sc.peek_number():
            raise sc.error(f"unexpected data after command {cmd!r}")
        index += 1
        if index == 0 and cmd not in "Mm":
            sc.i = at
            raise sc.error("path data must start with a moveto (M or m)")
        up, rel = cmd.upper(), cmd.islower()
        what = f"command {index} ({cmd!r})"

        def pt(name: str, what: str = what, rel: bool = rel,
               base: tuple[float, float] = cur) -> tuple[float, float]:
            x = sc.number(f"{name} x of {what}")
            y = sc.number(f"{name} y of {what}")
            return (base[0] + x, base[1] + y) if rel else (x, y)

        kind = up
        if up == "M":
            if seg:
                subpaths.append(seg)
            seg = []
            cur = start = pt("point")
            cmd = "l" if rel else "L"  # pairs after a moveto are implicit linetos
        elif up == "Z":
            if seg:
                subpaths.append(seg)
            seg, cur = [], start
        elif up in "LHV":
            if up == "L":
                p1 = pt("point")
            elif up == "H":
                x = sc.number(f"x of {what}")
                p1 = (cur[0] + x if rel else x, cur[1])
            else:
                y = sc.number(f"y of {what}")
                p1 = (cur[0], cur[1] + y if rel else y)
            seg.append(("L", cur, p1))
            cur = p1
        elif up in "CS":
            if up == "C":
                c1 = pt("first control point")
            else:
                c1 = (_reflect(prev_ctrl, cur) if prev_kind in "CS" and prev_ctrl else cur)
            c2 = pt("control point" if up == "S" else "second control point")
            p1 = pt("end point")
            seg.append(("C", cur, c1, c2, p1))
            cur, prev_ctrl = p1, c2
        elif up in "QT":
            if up == "Q":
                q = pt("control point")
            else:
                q = _reflect(prev_ctrl, cur) if prev_kind in "QT" and prev_ctrl else cur
            p1 = pt("end point")
            c1 = (cur[0] + 2 / 3 * (q[0] - cur[0]), cur[1] + 2 / 3 * (q[1] - cur[1]))
            c2 = (p1[0] + 2 / 3 * (q[0] - p1[0]), p1[1] + 2 / 3 * (q[1] - p1[1]))
            seg.append(("C", cur, c1, c2, p1))
            cur, prev_ctrl = p1, q
        else:  # A
            rx = sc.number(f"rx of {what}")
            ry = sc.number(f"ry of {what}")
            phi = sc.number(f"x-axis-rotation of {what}")
            large = sc.flag(f"large-arc-flag of {what}")
            sweep = sc.flag(f"sweep-flag of {what}")
            p1 = pt("end point")
            if p1 != cur:  # F.6.2: identical endpoints omit the arc
                if rx == 0.0 or ry == 0.0:
                    seg.append(("L", cur, p1))
                else:
                    seg.append(("A", cur, abs(rx), abs(ry), phi, large, sweep, p1))
            cur = p1
        prev_kind = kind
    if seg:
        subpaths.append(seg)
    out = []
    for s in subpaths:
        if s[0][1] != s[-1][-1]:
            s = [*s, ("L", s[-1][-1], s[0][1])]
        out.append(s)
    if not out:
        raise GeometryError(f"{where}: path data has no segments")
    return out


def _reflect(p: tuple[float, float] | None, about: tuple[float, float]) -> tuple[float, float]:
    assert p is not None
    return (2 * about[0] - p[0], 2 * about[1] - p[1])


# -------------------------------------------------------------------- transforms
_TF_RE = re.compile(r"\s*,?\s*([A-Za-z]+)\s*\(([^)]*)\)")


def parse_transform(text: str, where: str = "transform") -> NDArray[np.float64]:
    """A ``transform`` attribute as a 3×3 matrix (applied to column vectors ``(x, y, 1)``).

    Supports ``matrix(a b c d e f)``, ``translate(tx [ty])``, ``scale(sx [sy])``,
    ``rotate(deg [cx cy])``, ``skewX(deg)``, ``skewY(deg)``; a list composes left to right
    (the rightmost is applied to the points first).
    """
    m = np.eye(3)
    pos = 0
    text = text or ""
    while text[pos:].strip(_WSP + ","):
        mt = _TF_RE.match(text, pos)
        if not mt:
            raise GeometryError(f"{where}: malformed transform at character {pos}: {text!r}")
        name, body = mt.group(1), mt.group(2)
        sc = _Scanner(body, f"{where} {name}()")
        args = []
        while not sc.at_end():
            args.append(sc.number("a number"))
        n = len(args)
        ok = {"matrix": (6,), "translate": (1, 2), "scale": (1, 2), "rotate": (1, 3),
              "skewX": (1,), "skewY": (1,)}
        if name not in ok:
            raise GeometryError(f"{where}: unknown transform {name!r} in {text!r}")
        if n not in ok[name]:
            raise GeometryError(
                f"{where}: {name}() takes {' or '.join(map(str, ok[name]))} numbers, got {n}"
            )
        t = np.eye(3)
        if name == "matrix":
            a, b, c, d, e, f = args
            t[:2] = [[a, c, e], [b, d, f]]
        elif name == "translate":
            t[0, 2], t[1, 2] = args[0], args[1] if n == 2 else 0.0
        elif name == "scale":
            t[0, 0], t[1, 1] = args[0], args[1] if n == 2 else args[0]
        elif name == "rotate":
            a = math.radians(args[0])
            r = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0],
                          [0, 0, 1]])
            if n == 3:
                cx, cy = args[1], args[2]
                tr, back = np.eye(3), np.eye(3)
                tr[:2, 2], back[:2, 2] = (cx, cy), (-cx, -cy)
                r = tr @ r @ back
            t = r
        elif name == "skewX":
            t[0, 1] = math.tan(math.radians(args[0]))
        else:
            t[1, 0] = math.tan(math.radians(args[0]))
        m = m @ t
        pos = mt.end()
    return m


# -------------------------------------------------------------------- flattening
def _apply(m: NDArray, p) -> NDArray[np.float64]:
    p = np.asarray(p, dtype=np.float64)
    return p @ m[:2, :2].T + m[:2, 2]


def _cubic(p: NDArray, tol: float, out: list, depth: int = 0) -> None:
    """Append the flattened cubic ``p`` (4, 2) to ``out``, without its first point."""
    a, b = p[0], p[3]
    ab = b - a
    ll = float(ab @ ab)
    if ll > 0.0:
        t = np.clip(((p[1:3] - a) @ ab) / ll, 0.0, 1.0)
        dev = np.linalg.norm(p[1:3] - (a + t[:, None] * ab), axis=1).max()
    else:
        dev = np.linalg.norm(p[1:3] - a, axis=1).max()
    if dev <= tol or depth >= _MAX_DEPTH:
        out.append(b)
        return
    p01, p12, p23 = (p[0] + p[1]) / 2, (p[1] + p[2]) / 2, (p[2] + p[3]) / 2
    p012, p123 = (p01 + p12) / 2, (p12 + p23) / 2
    mid = (p012 + p123) / 2
    _cubic(np.array([p[0], p01, p012, mid]), tol, out, depth + 1)
    _cubic(np.array([mid, p123, p23, p[3]]), tol, out, depth + 1)


def arc_center(p0, p1, rx: float, ry: float, phi_deg: float, large: bool, sweep: bool):
    """SVG 1.1 F.6.5 endpoint to centre parameterisation (with the F.6.6 radii correction).

    Returns ``(cx, cy, rx, ry, theta1, dtheta, phi)``, angles in radians, ``rx, ry``
    enlarged when no ellipse of the given radii reaches both endpoints.
    """
    phi = math.radians(phi_deg % 360.0)
    cphi, sphi = math.cos(phi), math.sin(phi)
    dx2, dy2 = (p0[0] - p1[0]) / 2, (p0[1] - p1[1]) / 2
    x1p = cphi * dx2 + sphi * dy2
    y1p = -sphi * dx2 + cphi * dy2
    rx, ry = abs(rx), abs(ry)
    # F.6.6 and F.6.5.2 written in the ratios x1'/rx, y1'/ry, whose squares cannot
    # overflow where the radii's fourth powers would (radii 1e-300 and 1 beside each other).
    s = math.hypot(x1p / rx, y1p / ry)  # sqrt(Λ)
    if s > 1.0:
        rx, ry = rx * s, ry * s
        coef = 0.0  # the scaled ellipse has its centre midway between the endpoints
    else:
        coef = math.sqrt((1.0 - s) * (1.0 + s)) / s if s > 0 else 0.0
    if large == sweep:
        coef = -coef
    cxp, cyp = coef * rx * y1p / ry, -coef * ry * x1p / rx
    cx = cphi * cxp - sphi * cyp + (p0[0] + p1[0]) / 2
    cy = sphi * cxp + cphi * cyp + (p0[1] + p1[1]) / 2

    def angle(ux, uy, vx, vy):
        return math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)

    ux, uy = (x1p - cxp) / rx, (y1p - cyp) / ry
    vx, vy = (-x1p - cxp) / rx, (-y1p - cyp) / ry
    theta1 = angle(1.0, 0.0, ux, uy)
    dtheta = angle(ux, uy, vx, vy)
    if not sweep and dtheta > 0:
        dtheta -= 2 * math.pi
    elif sweep and dtheta < 0:
        dtheta += 2 * math.pi
    return cx, cy, rx, ry, theta1, dtheta, phi


def _arc(seg: tuple, m: NDArray, tol: float | None, out: list) -> NDArray | None:
    """Flatten an arc (into ``out``, without its first point); with ``tol=None`` return
    coarse samples for the bounding box instead."""
    _, p0, rx, ry, phi_deg, large, sweep, p1 = seg
    cx, cy, rx, ry, th1, dth, phi = arc_center(p0, p1, rx, ry, phi_deg, large, sweep)
    # Ellipse point = c + A (cos t, sin t), A = R(phi) diag(rx, ry); then the transform.
    a = m[:2, :2] @ np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]]
                             ) @ np.diag([rx, ry])
    c = _apply(m, (cx, cy))
    if tol is None:
        n = 16
    else:
        smax = float(np.linalg.norm(a, 2))
        ratio = min(tol / smax, 1.0) if smax > 0 else 1.0
        step = 2 * math.acos(1.0 - ratio)
        n = min(_MAX_ARC_STEPS, max(1, math.ceil(abs(dth) / step))) if step > 0 else \
            _MAX_ARC_STEPS
    t = th1 + dth * np.arange(1, n + 1) / n
    pts = c + np.column_stack([np.cos(t), np.sin(t)]) @ a.T
    pts[-1] = _apply(m, p1)  # the exact endpoint
    if tol is None:
        return pts
    out.extend(pts)
    return None


def flatten(subpath: list[tuple], m: NDArray, flatness: float = FLATNESS) -> NDArray[np.float64]:
    """The closed subpath's points after transform ``m``, curves flattened to
    ``flatness`` × the bounding-box diagonal of its end and control points."""
    ctrl = [_apply(m, subpath[0][1])[None]]
    for s in subpath:
        if s[0] == "A":
            ctrl.append(_arc(s, m, None, []))
        else:
            ctrl.append(_apply(m, s[1:]))
    ctrl_all = np.concatenate(ctrl)
    diag = math.hypot(*np.ptp(ctrl_all, axis=0))
    if not math.isfinite(diag):
        raise OverflowError("the curve's bounding box is not finite")
    tol = flatness * diag if diag > 0 else math.inf  # all one point: normalising rejects it
    out: list = [_apply(m, subpath[0][1])]
    for s in subpath:
        if len(out) > OUTLINE_MAX_POINTS:  # stop flattening: the file is refused anyway
            raise GeometryError(f"the outline has more than {OUTLINE_MAX_POINTS:,} points "
                                f"once its curves are flattened")
        if s[0] == "L":
            out.append(_apply(m, s[2]))
        elif s[0] == "C":
            _cubic(_apply(m, s[1:]), tol, out)
        else:
            _arc(s, m, tol, out)
    return np.array(out, dtype=np.float64).reshape(-1, 2)


# ------------------------------------------------------------------------ document
def _length(value: str | None, name: str, where: str) -> float | None:
    """An absolute length in metres; None when absent, unitless, or relative (%, em)."""
    if value is None:
        return None
    m = re.fullmatch(rf"\s*({_NUM_RE.pattern})\s*([A-Za-z%]*)\s*", value)
    if not m or not math.isfinite(float(m.group(1))):
        raise GeometryError(f"{where}: <svg> {name}={value!r} is not a length")
    unit = m.group(2).lower()
    if unit not in _LENGTH_UNITS:
        return None
    return float(m.group(1)) * _LENGTH_UNITS[unit]


def _user_unit(root: ET.Element, where: str) -> NDArray[np.float64] | None:
    """Metres per user unit (x, y) from the root's width/height and viewBox, if stated."""
    w = _length(root.get("width"), "width", where)
    h = _length(root.get("height"), "height", where)
    if w is None and h is None:
        return None
    vb = root.get("viewBox")
    if vb is None:
        return np.array([_LENGTH_UNITS["px"]] * 2)  # no viewBox: one user unit is 1 px
    sc = _Scanner(vb, f"{where}: <svg> viewBox")
    box = [sc.number("a number") for _ in range(4)]
    if not sc.at_end():
        raise sc.error("viewBox takes 4 numbers")
    vw, vh = box[2], box[3]
    if vw <= 0 or vh <= 0:
        raise GeometryError(f"{where}: <svg> viewBox width and height must be > 0, got {vb!r}")
    if (w is not None and w <= 0) or (h is not None and h <= 0):
        raise GeometryError(f"{where}: <svg> width and height must be > 0")
    sx = w / vw if w is not None else None
    sy = h / vh if h is not None else None
    sx, sy = sx or sy, sy or sx
    par = (root.get("preserveAspectRatio") or "").split()
    if par and par[0] == "none":
        return np.array([sx, sy])
    s = max(sx, sy) if "slice" in par else min(sx, sy)
    return np.array([s, s])


def _points_attr(text: str, where: str) -> NDArray[np.float64]:
    sc = _Scanner(text, where)
    nums = []
    while not sc.at_end():
        nums.append(sc.number("a coordinate"))
    if len(nums) % 2:
        raise GeometryError(f"{where}: points has an odd count of numbers ({len(nums)})")
    return np.array(nums, dtype=np.float64).reshape(-1, 2)


def _area(p: NDArray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def svg_outline(
    text: str, name: str = "SVG", flatness: float = FLATNESS
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """The first outline element of an SVG document, flattened and transformed.

    Returns
    -------
    points : ndarray of shape (K, 2)
        In the root's user coordinates (y down, as drawn).
    metres_per_unit : ndarray of shape (2,) or None
        Size of a user unit when the root ``<svg>`` has a ``width``/``height`` with an
        absolute unit (mm, cm, in, px at 96/in, pt, pc), scaled by its ``viewBox``; None
        for unitless or missing sizes.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise GeometryError(f"{name} is not valid SVG: {exc}") from None
    unit = _user_unit(root, name)
    counts: dict[str, int] = {}
    # Depth first in document order, with a stack instead of recursion: a file of a
    # thousand nested <g> reads like any other.
    stack: list[tuple[ET.Element, NDArray]] = [(root, np.eye(3))]
    while stack:
        el, m = stack.pop()
        tag = el.tag.rsplit("}", 1)[-1] if isinstance(el.tag, str) else ""
        if tag in _SKIP or not tag:
            continue
        counts[tag] = counts.get(tag, 0) + 1
        where = f"{name}: <{tag}> #{counts[tag]}" + (f" id={el.get('id')!r}" if el.get("id")
                                                      else "")
        with np.errstate(all="ignore"):  # overflow shows as non-finite points, below
            try:
                if el.get("transform"):  # SVG 2 also allows one on the root
                    m = m @ parse_transform(el.get("transform", ""), f"{where} transform")
                pts = None
                if tag in ("polygon", "polyline") and el.get("points"):
                    pts = _apply(m, _points_attr(el.get("points", ""), f"{where} points"))
                elif tag == "path" and el.get("d", "").strip():
                    subs = [flatten(s, m, flatness) for s in parse_path(el.get("d", ""), where)]
                    pts = max(subs, key=lambda p: abs(_area(p)))
            except (OverflowError, ZeroDivisionError, ValueError) as exc:
                if isinstance(exc, GeometryError):
                    raise
                raise GeometryError(f"{where}: its numbers are out of range (the arithmetic "
                                    f"overflows: {exc})") from None
        if pts is not None:
            if not np.all(np.isfinite(pts)):
                raise GeometryError(f"{where}: its numbers are out of range (the points "
                                    "overflow to infinity)")
            return pts, unit
        stack.extend((child, m) for child in reversed(el))
    raise GeometryError(f"{name}: no <polygon>, <polyline> or <path> found")


def svg_attachment(text: str, name: str = "SVG") -> NDArray[np.float64] | None:
    """The centre of the ``<circle>`` or ``<ellipse>`` with ``id="attachment"``, if any.

    A drawing says where its petiole attaches with such a mark (in Inkscape: draw a small
    circle, set its id in Object Properties). The centre is returned in the root's user
    coordinates, like :func:`svg_outline`'s points, with the ``transform`` of the element
    and of its groups applied (an affine map takes an ellipse's centre to the centre of
    the image). Marks inside ``<defs>`` and other non-rendered containers do not count.

    Returns
    -------
    ndarray of shape (2,) or None
        None when the document has no element with that id.

    Raises
    ------
    GeometryError
        When the element with that id is not a circle or an ellipse.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise GeometryError(f"{name} is not valid SVG: {exc}") from None
    stack: list[tuple[ET.Element, NDArray]] = [(root, np.eye(3))]
    while stack:  # document order, depth first, without recursion
        el, m = stack.pop()
        tag = el.tag.rsplit("}", 1)[-1] if isinstance(el.tag, str) else ""
        if tag in _SKIP or not tag:
            continue
        if el.get("transform"):
            with np.errstate(all="ignore"):  # overflow shows as a non-finite centre, below
                m = m @ parse_transform(el.get("transform", ""),
                                        f"{name}: <{tag}> id={el.get('id')!r} transform")
        if el.get("id") == ATTACHMENT_ID:
            if tag not in ("circle", "ellipse"):
                raise GeometryError(
                    f"{name}: the element with id={ATTACHMENT_ID!r} marks the petiole "
                    f"attachment and must be a <circle> or <ellipse>, got <{tag}>")
            centre = []
            for attr in ("cx", "cy"):
                value = el.get(attr, "0")
                sc = _Scanner(value, f"{name}: <{tag}> id={ATTACHMENT_ID!r} {attr}")
                centre.append(sc.number(attr))
                if not sc.at_end():
                    raise sc.error(f"{attr} must be a number in user units")
            with np.errstate(all="ignore"):
                at = _apply(m, centre)
            if not np.all(np.isfinite(at)):
                raise GeometryError(f"{name}: <{tag}> id={ATTACHMENT_ID!r}: its numbers are "
                                    "out of range (the centre, with its transforms, overflows "
                                    "to infinity)")
            return at
        stack.extend((child, m) for child in reversed(el))
    return None
