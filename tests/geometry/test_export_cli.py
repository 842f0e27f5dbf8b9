from __future__ import annotations

import json

import numpy as np
import pygltflib
import pytest

from leafwind.cli import main
from leafwind.geometry import default_leaf, polygon_area
from leafwind.geometry.export import glb_bytes, leaf_parts, obj_files


@pytest.fixture(scope="module")
def parts():
    return leaf_parts(default_leaf(), detail=4, fold=0.2, texture_size=64, rng=1)


def test_glb_round_trip(parts):
    doc = pygltflib.GLTF2.load_from_bytes(glb_bytes(parts))
    blob = doc.binary_blob()
    names = [n.name for n in doc.nodes]
    assert names[-1] == "leaf" and doc.scenes[0].nodes == [len(doc.nodes) - 1]
    assert set(names[:-1]) == {"lamina_upper", "lamina_lower", "petiole"}
    for part, mesh in zip(parts, doc.meshes, strict=True):
        prim = mesh.primitives[0]
        acc = doc.accessors[prim.attributes.POSITION]
        bv = doc.bufferViews[acc.bufferView]
        pos = np.frombuffer(blob, np.float32, acc.count * 3, bv.byteOffset).reshape(-1, 3)
        np.testing.assert_array_equal(pos, part.mesh.positions)
        assert acc.min == pytest.approx(part.mesh.positions.min(axis=0).tolist())
        ia = doc.accessors[prim.indices]
        dtype = {pygltflib.UNSIGNED_SHORT: np.uint16, pygltflib.UNSIGNED_INT: np.uint32}
        ib = doc.bufferViews[ia.bufferView]
        idx = np.frombuffer(blob, dtype[ia.componentType], ia.count, ib.byteOffset)
        np.testing.assert_array_equal(idx, part.mesh.indices.reshape(-1))
    mats = {m.name: m for m in doc.materials}
    assert mats["lamina_upper"].alphaMode == "MASK"
    assert mats["lamina_upper"].pbrMetallicRoughness.baseColorTexture is not None
    assert len(doc.images) == 2 and all(i.mimeType == "image/png" for i in doc.images)


def test_obj_objects_and_uvs(parts):
    files = obj_files(parts, "leaf")
    assert set(files) == {"leaf.obj", "leaf.mtl", "leaf_lamina_upper.png", "leaf_lamina_lower.png"}
    text = files["leaf.obj"].decode()
    lines = text.splitlines()
    assert [ln for ln in lines if ln.startswith("o ")] == ["o lamina", "o petiole"]
    assert "mtllib leaf.mtl" in lines
    v = np.array([ln.split()[1:] for ln in lines if ln.startswith("v ")], float)
    vt = np.array([ln.split()[1:] for ln in lines if ln.startswith("vt ")], float)
    f = np.array([[c.split("/")[0] for c in ln.split()[1:]] for ln in lines if ln.startswith("f ")],
                 int)
    assert len(v) == len(vt) == sum(p.mesh.vertex_count for p in parts)
    assert f.min() == 1 and f.max() == len(v)
    up = parts[0].mesh
    np.testing.assert_allclose(vt[: up.vertex_count, 1], 1 - up.uvs[:, 1], atol=1e-6)
    assert "map_Kd leaf_lamina_upper.png" in files["leaf.mtl"].decode()


def test_cli_writes_obj_and_preview(tmp_path, capsys):
    out = tmp_path / "leaf.obj"
    rc = main(["mesh", "-o", str(out), "--detail", "4", "--fold", "10", "--curl", "20",
               "--texture-size", "64", "--preview", str(tmp_path / "p.png")])
    assert rc == 0, capsys.readouterr().err
    for name in ("leaf.obj", "leaf.mtl", "leaf_lamina_upper.png", "p.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_outline_file_and_glb(tmp_path, capsys):
    pts = [[0, 0], [2, 1.5], [2.5, 4], [0, 7], [-2.5, 4], [-2, 1.5]]
    src = tmp_path / "o.json"
    src.write_text(json.dumps({"units": "cm", "points": pts}))
    out = tmp_path / "l.glb"
    assert main(["mesh", "--outline", str(src), "-o", str(out), "--texture-size", "32"]) == 0
    doc = pygltflib.GLTF2.load_from_bytes(out.read_bytes())
    assert len(doc.meshes) == 3
    assert "6 key points" in capsys.readouterr().out
    assert polygon_area(np.array(pts) / 100) > 0


@pytest.mark.parametrize("args", [
    ["--outline", "BOW"], ["--fold", "120"], ["--detail", "-2"], ["--outline", "missing.csv"],
    ["--max-triangles", "0"],
])
def test_cli_errors_one_line_and_no_files(tmp_path, capsys, args):
    bow = tmp_path / "bow.csv"
    bow.write_text("0,0\n1,1\n1,0\n0,1\n")
    args = [str(bow) if a == "BOW" else (str(tmp_path / a) if a.endswith(".csv") else a)
            for a in args]
    out = tmp_path / "out" / "leaf.obj"
    rc = main(["mesh", "-o", str(out), *args])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and err.startswith("leafwind: error:")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_cli_bad_suffix(tmp_path, capsys):
    assert main(["mesh", "-o", str(tmp_path / "leaf.stl")]) == 1
    assert ".obj or .glb" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
