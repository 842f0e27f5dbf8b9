"""The blade's bend and curl in a glTF export: morph targets with animated weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from leafwind.cli import main
from leafwind.export._morph import bend_targets
from leafwind.export.gltf import gltf_bytes, save_gltf
from leafwind.geometry import leaf_meshes
from leafwind.motion import bend_lamina
from leafwind.scene import load_scene


def _windy(n: int = 24):
    return load_scene().with_(layout={"kind": "canopy", "count": n}, wind={"preset": "gale"})


def test_the_fit_is_within_its_error_over_the_leaves_range():
    """The targets reproduce bend_lamina within the error they report, and the reported
    error is within 1 % of the lamina's length, at parameters drawn over the range; a
    degree too low for that is not chosen."""
    sc = _windy()
    fl = sc.rig.flutter
    mesh = leaf_meshes(sc.leaf_spec, sides="upper")["lamina"]
    frame = sc.leaf_spec.lamina_frame
    bt = bend_targets(mesh.positions, mesh.normals, frame, float(fl.bend.max()),
                      float(fl.curl.max()))
    assert bt.error <= 0.01 * frame[1]
    assert bend_targets(mesh.positions, mesh.normals, frame, float(fl.bend.max()),
                        float(fl.curl.max()), degree=bt.degree - 1).error > 0.01 * frame[1]
    rng = np.random.default_rng(2)
    bc = np.stack([rng.uniform(-bt.bend_max, bt.bend_max, 300),
                   rng.uniform(0, bt.curl_max, 300)], -1)
    want = bend_lamina(mesh.positions, bc, base=frame[0], length=frame[1], width=frame[2])
    got = mesh.positions + np.einsum("tk,kvc->tvc", bt.weights(bc), bt.positions)
    assert np.linalg.norm(got - want, axis=-1).max() <= bt.error * 1.05
    assert len(bt.names) == len(bt.powers) and bt.names[:2] == ["bend", "curl"]


def test_morphed_laminae_are_the_bent_blades_of_the_poses(tmp_path, validate, read_gltf):
    """Read back (node worlds, mesh positions plus the weighted targets at each key), every
    lamina vertex is where leafwind puts it (Poses.world · diag(s) · bend_lamina of
    Poses.bend) within the fit's error (scaled by the leaf's size) and float32 rounding;
    the validator reports nothing."""
    sc = _windy()
    out = tmp_path / "bend.glb"
    save_gltf(out, sc, bend=True, duration=1.0, fps=15, texture_resolution=16)
    report = validate(out)[0]
    assert (report["errors"], report["warnings"], report["infos"], report["hints"]) == \
        (0, 0, 0, 0), report["messages"][:3]
    f = read_gltf(out)
    mesh = next(m for m in f.doc.meshes if m.name == "leaf_lamina")
    prim = mesh.primitives[0]
    pos = f.accessor(prim.attributes.POSITION).astype(np.float64)
    deltas = np.stack([f.accessor(t["POSITION"]) for t in prim.targets]).astype(np.float64)
    assert mesh.extras["targetNames"][:2] == ["bend", "curl"] and len(mesh.weights) == \
        len(prim.targets) == deltas.shape[0]
    err = mesh.extras["leafwind"]["max_error_m"]
    times = np.arange(16) / 15.0
    poses = sc.rig.poses(times)
    world = f.world(times)
    frame = sc.leaf_spec.lamina_frame
    scale = np.asarray(sc.leaf_scale)
    bent_any = 0.0
    for i in range(sc.n_leaves):
        node = f.node_index(f"leaf_{i}_lamina")
        w = f.weights(node, times)
        assert w is not None and w.shape == (times.size, deltas.shape[0])
        morphed = pos + np.einsum("tk,kvc->tvc", w, deltas)                  # (T, V, 3)
        got = np.einsum("tab,tvb->tva", world[node][:, :3, :3], morphed) + \
            world[node][:, None, :3, 3]
        ref_local = bend_lamina(pos, poses.bend[i], base=frame[0], length=frame[1],
                                width=frame[2]) * scale[i]
        m = poses.world[i]
        want = np.einsum("tab,tvb->tva", m[:, :3, :3], ref_local) + m[:, None, :3, 3]
        d = np.linalg.norm(got - want, axis=-1).max()
        assert d <= err * scale[i] * 1.05 + 2e-6, (i, d, err * scale[i])
        bent_any = max(bent_any, float(np.abs(poses.bend[i]).max()))
    assert bent_any > 0.3   # the gale does bend the blades


def test_nothing_is_added_without_bend_or_where_leaves_do_not_bend(tmp_path, read_gltf,
                                                                   validate):
    """``bend=False`` (the default) writes no targets; a rigid scene with ``bend=True`` is
    the same file as without; tolerance and loop take the weights as they are (every key
    kept, the last key the first)."""
    rigid = load_scene().with_(motion={"flutter": 0, "bend": 0})
    kw = {"duration": 0.5, "texture_resolution": 16}
    assert gltf_bytes(rigid, bend=True, **kw) == gltf_bytes(rigid, **kw)
    sc = _windy(6)
    plain = gltf_bytes(sc, **kw)["scene.glb"]
    assert b'"targets"' not in plain and b'"weights"' not in plain
    out = tmp_path / "loop.glb"
    # 480 s: a whole number of every channel's cycle (2.5, 3, 4, 6 and 32 s)
    save_gltf(out, sc, bend=True, tolerance=1e-3, loop=True, duration=480.0, fps=0.25,
              texture_resolution=16)
    assert validate(out)[0]["errors"] == 0
    f = read_gltf(out)
    weights = [(kt, kv) for node, path, kt, kv in f.channels() if path == "weights"]
    assert len(weights) == sc.n_leaves
    for kt, kv in weights:
        kv = kv.reshape(kt.size, -1)
        assert kt.size == 121 and np.array_equal(kv[0], kv[-1])


def test_cli_bend_flag(tmp_path: Path, capsys):
    out = tmp_path / "b.glb"
    assert main(["export", "-o", str(out), "--bend", "--duration", "0.3",
                 "--texture-size", "16"]) == 0
    assert b'"path":"weights"' in out.read_bytes()
    for bad in ("b.usda", "b.html"):
        if bad.endswith(".usda"):
            pytest.importorskip("pxr")
        assert main(["export", "-o", str(tmp_path / bad), "--bend"]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--bend must be left out for a USD or web output" in err
        assert not (tmp_path / bad).exists()


def test_static_weights_are_written_on_their_nodes():
    """A lamina whose weights never change gets them as ``node.weights`` (read from the
    file's own JSON: pygltflib's Node has no such field): here every key is the same
    (two keys, the last the first)."""
    import json
    import struct

    sc = _windy(4)
    data = gltf_bytes(sc, bend=True, loop=True, duration=480.0, fps=1 / 480,
                      texture_resolution=16)["scene.glb"]
    n_js = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n_js])
    k = len(next(m for m in doc["meshes"] if m["name"] == "leaf_lamina")["weights"])
    lam = [n for n in doc["nodes"] if n["name"].endswith("_lamina")]
    assert len(lam) == 4 and k >= 5
    for node in lam:
        assert list(node)[-2:] == ["weights", "name"] and len(node["weights"]) == k
    assert "animations" not in doc or all(
        c["target"]["path"] != "weights" for a in doc["animations"] for c in a["channels"])
