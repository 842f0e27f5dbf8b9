"""Where a file outline's petiole attaches: declared, at the origin, or found."""

from __future__ import annotations

import json
import warnings
from importlib import resources

import numpy as np
import pytest

from leafwind.cli import main
from leafwind.errors import GeometryError, GeometryWarning
from leafwind.geometry import (
    default_leaf,
    default_outline,
    leaf_meshes,
    load_outline,
    polygon_area,
)
from leafwind.geometry._stalk import polygon_profile

NS = "http://www.w3.org/2000/svg"
# An ovate leaf drawn as an SVG usually is: 10 x 20 cm page, y down, tip up at (50, 20),
# base at (50, 180), far from the drawing's origin (the top left corner).
LEAF_D = "M 50 180 C 85 160 85 80 50 20 C 15 80 15 160 50 180 Z"
# The same leaf with a stalk drawn below the base, 2 units wide and 16 long.
STALK_D = ("M 51 196 L 51 179.5 C 85 160 85 80 50 20 C 15 80 15 160 49 179.5 L 49 196 Z")


def _svg(body: str, attrs: str = 'width="10cm" height="20cm" viewBox="0 0 100 200"') -> str:
    return f'<svg xmlns="{NS}" {attrs}>{body}</svg>'


def _no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeometryWarning)
        return fn(*args, **kwargs)


def test_svg_in_ordinary_coordinates_attaches_at_its_base(tmp_path):
    f = tmp_path / "leaf.svg"
    f.write_text(_svg(f'<path d="{LEAF_D}"/>'))
    o = _no_warnings(load_outline, f)
    # The base (drawing point (50, 180)) is the origin, the tip 16 cm up the midrib.
    assert np.min(np.linalg.norm(o, axis=1)) < 1e-12
    assert o[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    assert o[:, 1].max() == pytest.approx(0.16, rel=1e-9)
    tip = o[np.argmax(o[:, 1])]
    assert abs(tip[0]) < 1e-12
    assert o[:, 0].min() == pytest.approx(-o[:, 0].max(), rel=1e-9)  # centred on the midrib

    # The mesh: the petiole runs from the twig (origin) to the lamina's base, and the
    # lamina goes on along +Z, away from the twig: nothing of it behind the petiole's top.
    spec = default_leaf().with_outline(o)
    meshes = leaf_meshes(spec)
    lam, pet = meshes["lamina"].positions, meshes["petiole"].positions
    top = spec.petiole_length
    assert pet[:, 2].min() == pytest.approx(0.0, abs=1e-7)
    assert pet[:, 2].max() == pytest.approx(top, abs=1e-6)
    assert lam[:, 2].min() == pytest.approx(top, abs=1e-6)
    assert lam[:, 2].max() == pytest.approx(top + 0.16, abs=1e-6)
    base = lam[np.argmin(lam[:, 2])]
    assert np.hypot(base[0], base[1]) < 1e-6  # where the petiole ends
    assert np.abs(lam[:, 0]).max() < 0.05  # beside the petiole, not 3 cm off


def test_mesh_and_scene_check_take_such_an_svg_without_a_word(tmp_path, capsys):
    f = tmp_path / "leaf.svg"
    f.write_text(_svg(f'<path d="{LEAF_D}"/>'))
    assert main(["scene", "default"]) == 0
    scene = capsys.readouterr().out.replace('# outline = "leaf.csv"', 'outline = "leaf.svg"')
    (tmp_path / "s.toml").write_text(scene)
    assert main(["scene", "check", str(tmp_path / "s.toml")]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and ": ok:" in cap.out
    assert main(["mesh", "--texture-size", "16", "-o", str(tmp_path / "l.obj"),
                 "--outline", str(f)]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert "lamina 16.0 x" in cap.out
    verts = np.array([[float(x) for x in line.split()[1:4]]
                      for line in (tmp_path / "l.obj").read_text().splitlines()
                      if line.startswith("v ")])
    assert verts[:, 2].min() == pytest.approx(0.0, abs=1e-6)  # the petiole's base
    assert verts[:, 2].max() == pytest.approx(default_leaf().petiole_length + 0.16, abs=1e-5)


def test_a_stalk_marks_the_base_even_at_the_top(tmp_path):
    f = tmp_path / "stalk.svg"
    f.write_text(_svg(f'<path d="{STALK_D}"/>'))
    o = _no_warnings(load_outline, f)
    # The stalk's end (drawing y = 196) is the attachment; the tip is 17.6 cm up.
    assert o[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    assert o[:, 1].max() == pytest.approx(0.176, rel=1e-9)
    low = o[o[:, 1] < 1e-9]
    assert np.abs(low[:, 0]).max() == pytest.approx(0.001)  # the stalk's end, 2 mm wide
    # Drawn upside down (tip at the bottom of the page): the stalk still wins over the
    # documented end, and the outline is turned half a turn.
    g = tmp_path / "down.svg"
    g.write_text(_svg(f'<g transform="translate(0 200) scale(1 -1)"><path d="{STALK_D}"/></g>'))
    p = _no_warnings(load_outline, g)
    np.testing.assert_allclose(np.sort(p, axis=0), np.sort(o * [-1, 1], axis=0), atol=1e-12)


def test_without_a_stalk_the_base_is_the_bottom_and_a_cordate_sinus_is_found(tmp_path):
    # A heart-shaped (cordate) base, in the leaf frame's axes but far from the origin:
    # the attachment is the sinus between the lobes, on the midrib, not a lobe's bottom.
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    heart = np.column_stack([16 * np.sin(t) ** 3,
                             13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t)])
    heart = heart * [1, -1] + [300, 500]  # point down -> point up, far away (cm)
    f = tmp_path / "heart.csv"
    f.write_text("u,v\n" + "\n".join(f"{u:.9f},{v:.9f}" for u, v in heart))
    o = _no_warnings(load_outline, f, units="cm")
    sinus = heart[0] - [300, 500]  # t = 0: the notch between the lobes
    assert sinus[1] > heart[:, 1].min() - 500  # above the lobes' bottoms
    lowest_lobe = heart[:, 1].min() - 500
    np.testing.assert_allclose(o[:, 1].min() * 100, lowest_lobe - sinus[1], atol=1e-6)
    assert np.min(np.linalg.norm(o, axis=1)) < 1e-9  # the sinus is on the outline
    assert o[np.argmax(o[:, 1]), 1] > 0.2  # the tip is up


def test_files_in_the_leaf_frame_keep_their_origin(tmp_path):
    pts_cm = np.array([[0.0, 0.2], [3.0, 2.0], [0.0, 8.0], [-3.0, 2.0]])  # 2 mm gap
    (tmp_path / "a.csv").write_text("\n".join(f"{u},{v}" for u, v in pts_cm))
    o = _no_warnings(load_outline, tmp_path / "a.csv", units="cm")
    assert o[:, 1].min() == pytest.approx(0.002)  # not moved: within 5 % of the outline
    assert o[:, 1].max() == pytest.approx(0.08)
    # The shipped default leaf's file is in the leaf frame too: read as it always was.
    shipped = resources.files("leafwind").joinpath("data/cornus_walteri.json")
    with resources.as_file(shipped) as path:
        np.testing.assert_array_equal(_no_warnings(load_outline, path), default_outline())


def test_a_declared_attachment_is_used_as_given(tmp_path):
    leaf = np.add([[0.0, 0.0], [3.0, 2.0], [0.0, 8.0], [-3.0, 2.0]], [10.0, 20.0])
    (tmp_path / "a.json").write_text(json.dumps(
        {"units": "cm", "attachment": [10, 20], "points": leaf.tolist()}))
    (tmp_path / "b.csv").write_text(
        "# attachment: 10, 20\n" + "\n".join(f"{u} {v}" for u, v in leaf))
    # In the SVG the mark is in a group with its own transform, like the outline's.
    pts = " ".join(f"{-u},{-v}" for u, v in leaf)
    (tmp_path / "c.svg").write_text(_svg(
        f'<polygon points="{pts}"/><g transform="translate(-5 -10)">'
        f'<circle id="attachment" cx="-5" cy="-10" r="0.2"/></g>', ""))
    for name in ("a.json", "b.csv", "c.svg"):
        o = _no_warnings(load_outline, tmp_path / name, units="cm")
        assert o[:, 1].min() == pytest.approx(0.0, abs=1e-12), name
        assert o[:, 1].max() == pytest.approx(0.08), name
        assert polygon_area(o) == pytest.approx(24e-4), name
    # Inside the lamina (a peltate leaf's petiole meets the blade's middle): no warning.
    (tmp_path / "p.json").write_text(json.dumps(
        {"units": "cm", "attachment": [10, 23], "points": leaf.tolist()}))
    o = _no_warnings(load_outline, tmp_path / "p.json")
    assert o[:, 1].min() == pytest.approx(-0.03)


def test_a_declared_attachment_far_from_the_lamina_warns(tmp_path):
    (tmp_path / "far.json").write_text(json.dumps(
        {"units": "cm", "attachment": [0, -4], "points": [[0, 0], [3, 2], [0, 8], [-3, 2]]}))
    with pytest.warns(GeometryWarning, match=r"far\.json: the declared attachment is 4 cm "
                                             r"from the outline \(more than 5 % of its 8 cm"):
        o = load_outline(tmp_path / "far.json")
    assert o[:, 1].min() == pytest.approx(0.04)  # still where the file says


def test_cli_prints_the_warning_as_one_line(tmp_path, capsys):
    (tmp_path / "far.json").write_text(json.dumps(
        {"units": "cm", "attachment": [0, -4], "points": [[0, 0], [3, 2], [0, 8], [-3, 2]]}))
    assert main(["mesh", "--texture-size", "16", "-o", str(tmp_path / "l.glb"),
                 "--outline", str(tmp_path / "far.json")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("leafwind: warning: outline in far.json:")
    assert (tmp_path / "l.glb").is_file()
    assert main(["scene", "default"]) == 0
    scene = capsys.readouterr().out.replace('# outline = "leaf.csv"', 'outline = "far.json"')
    (tmp_path / "s.toml").write_text(scene)
    assert main(["scene", "check", str(tmp_path / "s.toml")]) == 0
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and "declared attachment is 4 cm" in cap.err
    assert ": ok:" in cap.out


@pytest.mark.parametrize(("name", "text", "needle"), [
    ("a.json", json.dumps({"attachment": "base", "points": [[0, 0], [1, 0], [0, 1]]}),
     "'attachment' must be two finite numbers"),
    ("a.json", json.dumps({"attachment": [0, True], "points": [[0, 0], [1, 0], [0, 1]]}),
     "'attachment' must be two finite numbers"),
    ("a.csv", "# attachment: 1\n0,0\n1,0\n0,1\n", "line 1: attachment must be two finite"),
    ("a.csv", "# attachment: 1, x\n0,0\n1,0\n0,1\n", "line 1: attachment must be two finite"),
    ("a.svg", _svg('<rect id="attachment" width="1" height="1"/><polygon points="0,0 1,0 0,1"/>'),
     "must be a <circle> or <ellipse>, got <rect>"),
    ("a.svg", _svg('<circle id="attachment" cx="1e999"/><polygon points="0,0 1,0 0,1"/>'),
     "cx is not finite"),
    # found by tests/test_fuzz.py: a finite centre whose transforms overflow (tan 90° is
    # 1.6e16, times 1e300)
    ("a.svg", _svg('<g transform="skewX(90)"><polygon points="0,0 1,0 0,1"/>'
                   '<circle id="attachment" cx="0" cy="0" transform="scale(1e300)"/></g>'),
     "id='attachment': its numbers are out of range"),
])
def test_bad_declarations_are_errors(tmp_path, name, text, needle):
    (tmp_path / name).write_text(text)
    with pytest.raises(GeometryError) as err:
        load_outline(tmp_path / name)
    assert needle in str(err.value), str(err.value)


def test_polygon_profile_is_exact():
    rect = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 4.0], [0.0, 4.0]])
    edges, width, centre = polygon_profile(rect, 8)
    np.testing.assert_allclose(edges, np.linspace(0, 4, 9))
    np.testing.assert_allclose(width, 2.0)
    np.testing.assert_allclose(centre, 1.0)
    # A triangle with its apex up: the mean width over a bin is the width at its middle.
    tri = np.array([[-1.0, 0.0], [3.0, 0.0], [1.0, 2.0]])
    edges, width, centre = polygon_profile(tri, 4)
    mid = (edges[:-1] + edges[1:]) / 2
    np.testing.assert_allclose(width, 4.0 * (1 - mid / 2), rtol=1e-12)
    np.testing.assert_allclose(centre, 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.sum(width * np.diff(edges)), polygon_area(tri))
