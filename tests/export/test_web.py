"""`leafwind export -o scene.html` / `--format web`: the live web page's files, without a
browser. The embedded payload decodes to the packed rig's arrays, the pose pass's GLSL is
the shared files' text, three.js is the pinned npm package's bytes, and bad input or a
scene too big for a page is one line, exit 1, nothing written. (The page itself runs in
Chromium in the browser tests.)"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from leafwind.cli import main
from leafwind.errors import ExportError
from leafwind.export import web as W
from leafwind.motion.packed import noise_channels, pack_rig
from leafwind.render import shaders as S
from leafwind.scene import Scene

ROOT = Path(__file__).resolve().parents[2]
NPM_THREE = ROOT / "tools" / "node_modules" / "three"


def _decode_html(text: str) -> tuple[dict, bytes]:
    """The header and binary an exported .html embeds (``window.LEAFWIND_DATA``)."""
    m = re.search(r"window\.LEAFWIND_DATA = \{header: (\".*?\"), binary: (\".*?\")\};", text,
                  re.S)
    assert m, "no embedded data"
    header = json.loads(json.loads(m.group(1).replace("<\\/", "</")))
    return header, base64.b64decode(json.loads(m.group(2)))


def _arrays(header: dict, blob: bytes) -> dict[str, np.ndarray]:
    out = {}
    for name, a in header["arrays"].items():
        assert a["offset"] % 4 == 0
        out[name] = np.frombuffer(blob, dtype=a["dtype"], count=a["length"] // 4,
                                  offset=a["offset"]).reshape(a["shape"])
    return out


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.default()


@pytest.fixture(scope="module")
def html(tmp_path_factory, scene) -> Path:
    out = tmp_path_factory.mktemp("web") / "scene.html"
    assert W.save_web(out, scene, texture_resolution=64) == [out]
    return out


def test_html_payload_is_the_packed_rig(html, scene):
    header, blob = _decode_html(html.read_text("utf-8"))
    a = _arrays(header, blob)
    pk = pack_rig(scene)
    np.testing.assert_array_equal(a["leaf_records"], pk.leaf_records())
    np.testing.assert_array_equal(a["twig_records"], pk.twig_records())
    np.testing.assert_array_equal(a["noise_exported"], pk.noise)
    np.testing.assert_array_equal(a["chan_exported"][:, :3], pk.chan_info[:, :3])
    np.testing.assert_array_equal(a["twig_index"], pk.twig_index)
    np.testing.assert_array_equal(a["struct_index"], pk.struct_index)
    np.testing.assert_array_equal(a["struct_records"][:, :6], pk.struct_records()[:, :6])
    assert header["leaves"] == pk.n_leaves and header["branches"] == pk.n_branches
    assert header["structural"] + header["twigs"] == pk.n_branches
    # The live wind's extras: rest positions and stems, from the layout.
    lay = scene.layout
    _, thick, share, stem = lay.sway_share()
    np.testing.assert_allclose(a["leaf_pos"][:, :3], lay.leaf_rest[:, :3, 3], rtol=1e-6)
    np.testing.assert_allclose(a["twig_stem"][:, :2],
                               np.stack([thick, share], -1)[pk.twig_index], rtol=1e-6)
    np.testing.assert_allclose(a["struct_records"][:, 7, :3],
                               lay.branch_rest[stem, :3, 3][pk.struct_index], rtol=1e-6)
    # Every array is in the blob, back to back.
    assert sum(x["length"] for x in header["arrays"].values()) == len(blob)


def test_html_glsl_is_the_shared_program(html, scene):
    header, _ = _decode_html(html.read_text("utf-8"))
    g = header["glsl"]
    leaf = ["PART_LEAF", "FLUTTER", "LIVE"] if scene.rig.flutter is not None else \
        ["PART_LEAF", "LIVE"]
    assert g["pose_leaf"] == S.source("pose.vert", "es300", *leaf)
    assert g["pose_twig"] == S.source("pose.vert", "es300", "PART_TWIG", "LIVE")
    assert g["pose_struct"] == S.source("pose.vert", "es300", "PART_STRUCT", "LIVE")
    assert g["bend"] == S.glsl_file("bend.glsl")
    for f in ("noise.glsl", "drive.glsl", "sway.glsl", "pose_pass.vert"):
        assert S.glsl_file(f) in g["pose_leaf"]


def test_channel_kinds(html, scene):
    """chan.w tells the page how a live speed change rescales each channel's period."""
    header, blob = _decode_html(html.read_text("utf-8"))
    kinds = _arrays(header, blob)["chan_exported"][:, 3]
    rig = scene.rig
    rows = {id(c): i for i, c in enumerate(noise_channels(rig))}
    gust = {rows[id(c)] for d in (*rig.leaves.drives, *rig.branches.drives)
            for c in d.gust_lattice}
    flutter = {rows[id(c)] for d in rig.flutter.drives for c in d.bank}
    assert gust and flutter
    assert set(np.flatnonzero(kinds == 2)) == gust
    assert set(np.flatnonzero(kinds == 0)) == flutter
    assert set(np.unique(kinds)) == {0.0, 1.0, 2.0}


def test_presets_share_the_channel_layout(html, scene):
    header, blob = _decode_html(html.read_text("utf-8"))
    a = _arrays(header, blob)
    names = [p["name"] for p in header["presets"]]
    assert "gale" in names and "calm" in names
    for p in header["presets"]:
        assert a[p["noise"]].shape[0] == a["noise_exported"].shape[0]
        assert np.isfinite(a[p["noise"]]).all()
    # Turbulence changes beta: a gale's leaf tables differ from a calm's.
    gale = next(p for p in header["presets"] if p["name"] == "gale")
    calm = next(p for p in header["presets"] if p["name"] == "calm")
    assert not np.array_equal(a[gale["noise"]], a[calm["noise"]])
    assert header["wind"]["speed"] == pytest.approx(scene.wind.speed)
    # The scene's own preset reads the exported wind's tables, and no table is there twice.
    own = next(p for p in header["presets"] if p["name"] == scene.config.wind.preset)
    assert own["noise"] == "noise_exported" and own["chan"] == "chan_exported"
    tables = [a[k] for k in a if k.startswith("noise_")]
    assert not any(x.shape == y.shape and np.array_equal(x, y)
                   for i, x in enumerate(tables) for y in tables[i + 1:])


def test_html_is_self_contained(html):
    text = html.read_text("utf-8")
    # No network: no http(s) URL is loaded (three.js's own comments aside, no src/href).
    assert not re.search(r"""(src|href)\s*=\s*["']https?:""", text)
    assert "window.leafwind = {" in text and '"three/core"' in text
    assert text.count("<script") == 2 and "</script" not in text.split("<script>", 1)[1] \
        .split("</script>", 1)[0].replace("<\\/script", "")


def test_folder_export(tmp_path, scene):
    out = tmp_path / "site"
    assert main(["export", "-o", f"{out}/", "--format", "web", "--texture-size", "32"]) == 0
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert files == sorted(["index.html", "leafwind-wind.js", "leafwind-scene.json",
                            "leafwind-scene.bin", *("three/" + f for f in W.THREE_FILES)])
    header = json.loads((out / "leafwind-scene.json").read_text())
    a = _arrays(header, (out / "leafwind-scene.bin").read_bytes())
    np.testing.assert_array_equal(a["leaf_records"], pack_rig(scene).leaf_records())
    index = (out / "index.html").read_text()
    assert "./three/build/three.module.js" in index and "leafwind-scene.json" in index
    for f in W.THREE_FILES:
        assert (out / "three" / f).read_bytes() == W._three_sources()[f]
    assert not [p for p in tmp_path.iterdir() if p.name != "site"]  # no temporary left
    # A second export replaces the folder whole.
    (out / "stale.txt").write_text("old")
    assert main(["export", "-o", str(out), "--format", "web", "--texture-size", "32"]) == 0
    assert not (out / "stale.txt").exists() and (out / "index.html").exists()


@pytest.mark.skipif(not (NPM_THREE / "package.json").exists(),
                    reason="tools/node_modules/three not installed (make test installs it)")
def test_vendored_three_is_the_pinned_npm_package():
    pkg = json.loads((NPM_THREE / "package.json").read_text())
    assert pkg["version"] == W.THREE_VERSION
    pinned = json.loads((ROOT / "tools" / "package.json").read_text())["dependencies"]["three"]
    assert pinned == W.THREE_VERSION
    for f in W.THREE_FILES:
        assert W._three_sources()[f] == (NPM_THREE / f).read_bytes(), f


def test_three_licence_is_shipped():
    text = W._three_sources()["LICENSE"].decode()
    assert "MIT" in text and "three.js authors" in text.lower()


@pytest.mark.parametrize(("args", "param"), [
    (["-o", "OUT/x.html", "--format", "bogus"], "--format"),
    (["-o", "OUT/x.glb", "--format", "web"], "--output"),
    (["-o", "OUT/site", "--format", "html"], "--output"),
    (["-o", "OUT/x.html", "--tolerance", "1e-3"], "--tolerance"),
])
def test_cli_bad_input(tmp_path, capsys, args, param):
    args = [a.replace("OUT", str(tmp_path)) for a in args]
    assert main(["export", *args]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and param in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_too_big_for_a_page(tmp_path, capsys, monkeypatch):
    import leafwind._budget as B

    monkeypatch.setattr(B, "WEB_MAX_BYTES", 1000)
    out = tmp_path / "big.html"
    with pytest.raises(ExportError) as e:
        W.save_web(out, Scene.default(), texture_resolution=32)
    assert e.value.param == "scene" and "MiB" in str(e.value.allowed)
    assert main(["export", "-o", str(out), "--texture-size", "32"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "leaves" in err
    assert list(tmp_path.iterdir()) == []


def test_too_many_leaves_for_webgl_textures(monkeypatch):
    import leafwind._budget as B

    monkeypatch.setattr(B, "WEB_TEXTURE_SIDE", 8)  # 8 x 8 texels: 0 leaves a row at 9 each
    with pytest.raises(ExportError) as e:
        W.web_payload(Scene.default(), presets=False)
    assert e.value.param == "scene" and "leaves" in str(e.value.value)


def test_shader_bounds_match_the_export():
    """The exporter's limits are the shader's own constants."""
    text = S.glsl_file("pose_pass.vert")
    assert f"#define STRUCT_TEXELS {W.STRUCT_TEXELS}" in text
    assert f"#define STRUCT_MAX_DEPTH {W.STRUCT_MAX_DEPTH}" in text
    # The live onset's power law is motion/wind.py's (onset_speed).
    from leafwind.motion import wind

    m = re.search(r"4\.5 \* pow\(max\(d, 1e-6\) / 0\.004, ([0-9.]+)\)", S.glsl_file("sway.glsl"))
    assert m and float(m.group(1)) == pytest.approx(wind._ONSET_EXPONENT, rel=1e-7)
    assert wind._ONSET_TWIG == (0.004, 4.5)


def test_too_deep_a_chain(monkeypatch):
    monkeypatch.setattr(W, "STRUCT_MAX_DEPTH", 2)
    with pytest.raises(ExportError) as e:
        W.web_payload(Scene.default(), presets=False)
    assert e.value.param == "scene" and "chain" in str(e.value.value)


@pytest.mark.skipif(shutil.which("node") is None or not (NPM_THREE / "package.json").exists(),
                    reason="node and tools/node_modules/three are needed (make test has them)")
def test_js_wind_formulas_are_pythons(tmp_path):
    """The page's live wind (leafwind-wind.js ``windFormulas``, run by node) computes what
    motion/wind.py and motion/flutter.py compute, at every speed of the presets' range."""
    from leafwind.motion.flutter import flutter_factor, reconfiguration
    from leafwind.motion.wind import Wind

    src = (ROOT / "src" / "leafwind" / "web" / "leafwind-wind.js").read_text()
    three = (NPM_THREE / "build" / "three.module.js").as_uri()
    mod = tmp_path / "lw.mjs"
    mod.write_text(src.replace('from "three"', f'from "{three}"'))
    speeds = [0.0, 0.2, 1.0, 2.5, 4.5, 7.0, 9.5, 12.5, 19.0, 40.0, 100.0]
    run = tmp_path / "run.mjs"
    run.write_text(f"const m = await import({json.dumps(mod.as_uri())});\n"
                   f"const v = {json.dumps(speeds)};\n"
                   "const F = m.windFormulas;\n"
                   "console.log(JSON.stringify(Object.fromEntries("
                   "Object.keys(F).map((k) => [k, v.map(F[k])]))));\n")
    r = subprocess.run(["node", str(run)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    winds = [Wind(speed=v) for v in speeds]
    np.testing.assert_allclose(js["strength"], [w.strength for w in winds], rtol=1e-12)
    np.testing.assert_allclose(js["periodFactor"], [w.period_factor for w in winds],
                               rtol=1e-12)
    np.testing.assert_allclose(js["gustPeriod"], [w.gust_spec(0).period for w in winds],
                               rtol=1e-12)
    np.testing.assert_allclose(js["flutter"], [flutter_factor(v) for v in speeds], rtol=1e-12)
    np.testing.assert_allclose(js["reconfiguration"], [reconfiguration(v) for v in speeds],
                               rtol=1e-12)
