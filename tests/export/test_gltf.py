"""glTF export: valid by the Khronos validator, faithful to leafwind's poses, well-formed keys."""

from __future__ import annotations

import json
import struct
from dataclasses import replace

import numpy as np
import pytest

from leafwind.errors import ExportError
from leafwind.export.gltf import _nearest_rigid, bake, gltf_bytes, key_times, save_gltf
from leafwind.motion import mat_petiole_straight
from leafwind.scene import Scene
from leafwind.scene.config import load_scene_config, parse_scene_config


def scene(**cfg) -> Scene:
    return Scene(parse_scene_config(cfg))


SCENES = {
    "default": lambda: Scene(load_scene_config()).with_(duration=2.0),
    "twig": lambda: scene(seed=3, duration=2.0, fps=30.0,
                          layout={"kind": "twig", "pairs": 3, "variation": 0.3}),
    "canopy200": lambda: scene(seed=5, duration=1.0, fps=24.0,
                               layout={"kind": "canopy", "count": 200}),
    "branch": lambda: scene(seed=2, duration=1.0, fps=12.0,
                            layout={"kind": "tree", "preset": "branch"}),
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Each scene exported as .glb once (and the default also as .gltf)."""
    out = tmp_path_factory.mktemp("gltf")
    files = {}
    for name, make in SCENES.items():
        sc = make()
        files[name] = (sc, save_gltf(out / f"{name}.glb", sc)[0])
    sc = SCENES["default"]()
    files["default_gltf"] = (sc, save_gltf(out / "separate" / "default.gltf", sc)[-1])
    return files


def test_validator_reports_no_errors_and_no_warnings(exported, validate):
    reports = validate(*(path for _, path in exported.values()))
    for r in reports:
        assert (r["errors"], r["warnings"]) == (0, 0), r["messages"][:5]


def test_gltf_variant_writes_bin_and_texture_beside_it(exported, read_gltf):
    _, path = exported["default_gltf"]
    import hashlib

    names = sorted(p.name for p in path.parent.iterdir())
    f = read_gltf(path)
    # Side files carry the hash of their bytes, so this .gltf names its own buffer.
    bin_name, png_name = f.doc.buffers[0].uri, f.doc.images[0].uri
    assert names == sorted([bin_name, "default.gltf", png_name])
    for name, base, suffix in ((bin_name, "default", ".bin"), (png_name, "default_leaf", ".png")):
        data = (path.parent / name).read_bytes()
        assert name == f"{base}.{hashlib.sha256(data).hexdigest()[:12]}{suffix}"
    assert (path.parent / png_name).read_bytes().startswith(b"\x89PNG")
    assert f.doc.buffers[0].byteLength == (path.parent / bin_name).stat().st_size


def _reference(sc: Scene, times):
    """World transforms leafwind computes for each exported node name."""
    poses = sc.poses(times)
    # glTF nodes hold rigid transforms only: where an attachment is not (see
    # test_leaf_frames_are_leafwinds), the reference uses the nearest rotation too.
    base = poses.branch[sc.rig.branch_index] @ _nearest_rigid(sc.rig.attachment)[:, None]
    # The lamina's world is base · local · F (the flutter, about the lamina's base).
    fl = np.eye(4) if poses.flutter is None else sc.rig.flutter.mats(poses.flutter)
    poses = replace(poses, base=base, world=base @ poses.local @ fl)
    s = sc.leaf_scale
    scale = np.zeros((len(s), 1, 4, 4))
    scale[:, 0, [0, 1, 2], [0, 1, 2]] = s[:, None]
    scale[:, 0, 3, 3] = 1.0
    local = poses.local.copy()
    local[..., :3, 3] /= s[:, None, None]
    petiole = scale @ mat_petiole_straight(local, sc.leaf_spec.petiole_length)
    ref = {f"branch_{b}": poses.branch[b] for b in range(poses.branch.shape[0])}
    for i in range(poses.world.shape[0]):
        ref[f"leaf_{i}"] = poses.base[i]
        ref[f"leaf_{i}_lamina"] = poses.world[i] @ scale[i]
        ref[f"leaf_{i}_petiole"] = poses.base[i] @ petiole[i]
    return ref


@pytest.mark.parametrize("name", list(SCENES))
def test_round_trip_matches_leafwind_poses_at_key_times(exported, read_gltf, name):
    sc, path = exported[name]
    f = read_gltf(path)
    times, _ = key_times(sc.config.duration, sc.config.fps)
    world = f.world(times)
    ref = _reference(sc, times)
    names = [n.name for n in f.doc.nodes]
    assert set(ref) <= set(names)
    worst = max(np.abs(world[names.index(k)] - v).max() for k, v in ref.items())
    assert worst < 1e-5


@pytest.mark.parametrize("name", ["twig", "canopy200"])
def test_leaf_frames_are_leafwinds(exported, read_gltf, name):
    """Leaf frame nodes at rest = Poses.base, wherever leafwind's attachments are rigid."""
    sc, path = exported[name]
    rot = sc.rig.attachment[:, :3, :3]
    shear = np.abs(rot @ rot.transpose(0, 2, 1) - np.eye(3)).max()
    assert shear < 1e-9, f"leaf attachments are not rigid (|RRᵀ − I| = {shear:.2g})"
    f = read_gltf(path)
    world = f.world([0.0])
    base = sc.poses(np.zeros(1)).base
    for i in range(len(base)):
        assert np.abs(world[f.node_index(f"leaf_{i}")] - base[i]).max() < 1e-5


def test_hierarchy_is_leafwinds(exported, read_gltf):
    sc, path = exported["canopy200"]
    f = read_gltf(path)
    nodes = f.doc.nodes
    parent = {c: i for i, n in enumerate(nodes) for c in (n.children or [])}
    rig = sc.rig
    for b, p in enumerate(rig.branches.parent):
        i = f.node_index(f"branch_{b}")
        if p < 0:
            assert i not in parent and i in f.doc.scenes[0].nodes
        else:
            assert nodes[parent[i]].name == f"branch_{p}"
    for i, b in enumerate(rig.branch_index):
        leaf = f.node_index(f"leaf_{i}")
        assert nodes[parent[leaf]].name == f"branch_{b}"
        kids = {nodes[c].name for c in nodes[leaf].children}
        assert kids == {f"leaf_{i}_lamina", f"leaf_{i}_petiole"}
    # One shared mesh for every lamina, one for every petiole, one for every branch.
    meshes = {n.mesh for n in nodes if n.mesh is not None}
    assert len(meshes) == len(f.doc.meshes) == 3
    lamina = nodes[f.node_index("leaf_0_lamina")]
    mat = f.doc.materials[f.doc.meshes[lamina.mesh].primitives[0].material]
    assert mat.doubleSided and mat.pbrMetallicRoughness.baseColorTexture.index == 0


def test_keys_are_well_formed(exported, read_gltf):
    _, path = exported["twig"]
    f = read_gltf(path)
    anim = f.doc.animations
    assert len(anim) == 1
    paths = {(n, p) for n, p, _, _ in f.channels()}
    assert {p for _, p in paths} == {"translation", "rotation", "scale"}
    for s in anim[0].samplers:
        t = f.accessor(s.input)[:, 0]
        acc = f.doc.accessors[s.input]
        assert t.dtype == np.float32 and t[0] == 0.0
        assert np.all(np.diff(t) > 0)
        assert acc.min == [float(t.min())] and acc.max == [float(t.max())]
    for _, path_, _, v in f.channels():
        if path_ == "rotation":
            v = v.astype(np.float64)
            assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6)
            assert np.all(np.sum(v[1:] * v[:-1], axis=1) > 0)   # no long-way slerps


def test_leaf_channels_carry_the_local_motion(exported, read_gltf):
    sc, path = exported["twig"]
    f = read_gltf(path)
    times, _ = key_times(sc.config.duration, sc.config.fps)
    local = sc.rig.leaves.evaluate(times).local
    lamina = f.node_index("leaf_2_lamina")
    tr = {p: v for n, p, _, v in f.channels() if n == lamina}
    assert set(tr) == {"translation", "rotation"}
    # The key is local · F: the paper's (SX, SY, 0), then the flutter about the lamina base.
    fl, _ = sc.rig.flutter.evaluate(times)
    key = local @ sc.rig.flutter.mats(fl)
    assert np.allclose(tr["translation"], key[2, :, :3, 3], atol=1e-7)
    # With the flutter off, exactly the paper's (SX, SY, 0).
    rigid = local[2, :, :3, 3]
    assert np.allclose(rigid[:, 2], 0.0)
    assert np.abs(tr["translation"] - rigid).max() > 1e-5   # the flutter is in the key


def _loop_scene(**extra) -> Scene:
    # Periods 4, 6 and 12 s, no gust (32 s): the motion loops after 12 s; branches: 12 s.
    return scene(seed=2, duration=12.0, fps=5.0, wind={"gustiness": 0.0},
                 layout={"kind": "twig", "pairs": 1},
                 motion={"x": {"period": 4.0}, "y": {"period": 6.0}, "r": {"period": 12.0}},
                 **extra)


def test_looping_scene_ends_on_its_first_key(tmp_path, read_gltf, validate):
    sc = _loop_scene()
    path = save_gltf(tmp_path / "loop.glb", sc)[0]
    f = read_gltf(path)
    assert f.doc.extras["leafwind"]["loop"] is True
    chans = f.channels()
    assert chans
    for _, _, t, v in chans:
        assert t[-1] == np.float32(12.0)
        assert np.array_equal(v[-1], v[0])
    # The last key is also what leafwind computes at t = duration (the motion loops).
    times, _ = key_times(12.0, 5.0)
    world = f.world(times[-1:])
    ref = _reference(sc, times[-1:])
    names = [n.name for n in f.doc.nodes]
    assert max(np.abs(world[names.index(k)] - v).max() for k, v in ref.items()) < 1e-5
    assert validate(path)[0]["errors"] == 0


def test_loop_cannot_be_forced_on_motion_that_does_not_loop():
    with pytest.raises(ExportError, match="whole multiple"):
        gltf_bytes(SCENES["default"](), loop=True)


def test_key_reduction_stays_within_tolerance_between_kept_keys(tmp_path, read_gltf, validate):
    sc = scene(seed=5, duration=2.0, fps=30.0, layout={"kind": "canopy", "count": 60})
    full = read_gltf(save_gltf(tmp_path / "full.glb", sc)[0])
    path = save_gltf(tmp_path / "reduced.glb", sc, tolerance=1e-4)[0]
    red = read_gltf(path)
    assert validate(path)[0] == {**validate(path)[0], "errors": 0, "warnings": 0}
    n_full = sum(len(t) for _, _, t, _ in full.channels())
    n_red = sum(len(t) for _, _, t, _ in red.channels())
    assert n_red < n_full
    times, _ = key_times(2.0, 30.0)
    ref = _reference(sc, times)
    world = red.world(times)              # every original key: most were dropped
    names = [n.name for n in red.doc.nodes]
    assert max(np.abs(world[names.index(k)] - v).max() for k, v in ref.items()) < 1e-3
    mid = 0.5 * (times[1:] + times[:-1])  # between keys: as the full clip interpolates
    assert np.nanmax(np.abs(red.world(mid) - full.world(mid))) < 1e-3


def test_glb_layout(exported):
    _, path = exported["default"]
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<III", data)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A and jlen % 4 == 0
    doc = json.loads(data[20:20 + jlen])
    assert doc["asset"]["version"] == "2.0"
    assert doc["extras"]["leafwind"]["keys"] == 61


@pytest.mark.parametrize("tolerance", [None, 1e-4])
def test_channels_share_buffer_views(tmp_path, read_gltf, tolerance):
    """The channels that keep every key share one buffer view (each accessor at its
    byteOffset, in order, 4-byte aligned, inside the view), whatever the chunks: a few
    views for a canopy, not one per channel; reduced channels break the run."""
    sc = scene(seed=7, duration=1.0, fps=24.0, layout={"kind": "canopy", "count": 30})
    f = read_gltf(save_gltf(tmp_path / "v.glb", sc, texture_resolution=16, tolerance=tolerance,
                            leaves_per_chunk=7)[0])
    outputs = [f.doc.animations[0].samplers[ch.sampler].output
               for ch in f.doc.animations[0].channels]
    assert len(outputs) > 100
    by_view: dict[int, list] = {}
    for a in outputs:
        acc = f.doc.accessors[a]
        by_view.setdefault(acc.bufferView, []).append(acc)
    for view, accs in by_view.items():
        ends = [acc.byteOffset + 4 * acc.count * _width(acc.type) for acc in accs]
        starts = [acc.byteOffset for acc in accs]
        assert starts[0] == 0 and starts[1:] == ends[:-1], view  # packed, in channel order
        assert all(s % 4 == 0 for s in starts)
        assert ends[-1] == f.doc.bufferViews[view].byteLength
    if tolerance is None:
        assert len(by_view) == 1
        assert len(f.doc.bufferViews) < 20
    else:
        assert 1 < len(by_view) < len(outputs)


def _width(type_: str) -> int:
    return {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[type_]


def test_broken_file_is_reported(tmp_path, exported, validate):
    """A non-unit quaternion in an animation output must fail validation."""
    _, path = exported["default"]
    data = bytearray(path.read_bytes())
    jlen = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + jlen])
    sampler = next(doc["animations"][0]["samplers"][c["sampler"]]
                   for c in doc["animations"][0]["channels"] if c["target"]["path"] == "rotation")
    acc = doc["accessors"][sampler["output"]]
    view = doc["bufferViews"][acc["bufferView"]]
    start = 20 + jlen + 8 + view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    q = np.frombuffer(bytes(data[start:start + 16]), dtype=np.float32) * 1.5
    data[start:start + 16] = q.astype(np.float32).tobytes()
    broken = tmp_path / "broken.glb"
    broken.write_bytes(bytes(data))
    report = validate(broken)[0]
    assert report["errors"] > 0
    assert any("QUATERNION" in m["code"] or "NON_UNIT" in m["code"] for m in report["messages"])


def test_key_times_are_float32_safe():
    t, t32 = key_times(10.0, 30.0)
    assert t.size == 301 and t32[0] == 0 and np.all(np.diff(t32) > 0)
    # At the longest duration and highest rate the scene limits allow, float32 times stay
    # strictly increasing (float32 steps are 1/4096 s at 3600 s, keys 1/240 s apart).
    t, t32 = key_times(3600.0, 240.0)
    assert np.all(np.diff(t32) > 0) and t32[-1] == np.float32(3600.0)
    with pytest.raises(ExportError, match="duration"):
        key_times(20000.0, 30.0)   # past the one limit every command shares


@pytest.mark.parametrize("kwargs, match", [
    ({"fps": 0.0}, "fps"), ({"duration": -1.0}, "duration"), ({"tolerance": -1e-3}, "tolerance"),
    ({"texture_resolution": 4}, "texture_resolution"), ({"loop": "yes"}, "loop"),
    ({"leaves_per_chunk": 0}, "leaves_per_chunk"),
])
def test_bad_options_raise_export_error(kwargs, match):
    with pytest.raises(ExportError, match=match):
        gltf_bytes(SCENES["default"](), **kwargs)


def test_same_seed_same_bytes():
    a = gltf_bytes(SCENES["twig"](), texture_resolution=64)
    b = gltf_bytes(SCENES["twig"](), texture_resolution=64)
    assert a == b


@pytest.mark.parametrize("tolerance", [None, 1e-4])
def test_chunked_bake_gives_the_same_bytes(tolerance):
    """Leaves baked a few at a time (memory bounded) give the file of one pass over all."""
    sc = scene(seed=7, duration=1.0, fps=24.0, layout={"kind": "canopy", "count": 40})
    one = gltf_bytes(sc, texture_resolution=32, tolerance=tolerance, leaves_per_chunk=1000)
    assert gltf_bytes(sc, texture_resolution=32, tolerance=tolerance, leaves_per_chunk=7) == one


def test_bake_matches_the_chunked_tracks(read_gltf, tmp_path):
    """bake() (everything at once) holds what the chunked packer wrote, to float32."""
    sc = scene(seed=7, duration=1.0, fps=24.0, layout={"kind": "canopy", "count": 12})
    times, _ = key_times(1.0, 24.0)
    clip = bake(sc, times)
    f = read_gltf(save_gltf(tmp_path / "c.glb", sc, texture_resolution=32,
                            leaves_per_chunk=5)[0])
    got = {(node, path): v for node, path, _, v in f.channels()}
    for i in range(12):
        la, pe = f.node_index(f"leaf_{i}_lamina"), f.node_index(f"leaf_{i}_petiole")
        np.testing.assert_allclose(got[la, "translation"], clip.lamina_t[i], atol=1e-6)
        np.testing.assert_allclose(got[la, "rotation"], clip.lamina_r[i], atol=1e-6)
        np.testing.assert_allclose(got[pe, "rotation"], clip.petiole_r[i], atol=1e-6)
        np.testing.assert_allclose(got[pe, "scale"], clip.petiole_s[i], atol=1e-6)


def test_own_json_writer_matches_pygltflib():
    from leafwind._gltf import _plain
    from leafwind.export.gltf import scene_packer

    for tolerance in (1e-3, None):  # entries as JsonDicts and as JSON text
        p = scene_packer(SCENES["twig"](), texture_resolution=32, tolerance=tolerance)
        doc, _, _, _ = p._finish(embed=True, stem="")
        assert _plain(doc) == json.loads(_as_objects(doc).gltf_to_json())


def test_bark_tubes_taper_as_the_trees_branches(exported, read_gltf):
    from leafwind.export._bake import bark_tapers

    sc, path = exported["branch"]
    f = read_gltf(path)
    tapers = bark_tapers(sc)
    assert np.all(np.abs(tapers - sc.layout.top_ratio) <= 0.025 + 1e-12)
    for b in range(len(sc.rig.branches)):
        mesh = f.doc.meshes[f.doc.nodes[f.node_index(f"branch_{b}_mesh")].mesh]
        pos = f.accessor(mesh.primitives[0].attributes.POSITION)
        ring = np.hypot(pos[:, 0], pos[:, 1])
        top, base = ring[pos[:, 2] > 0.5].max(), ring[pos[:, 2] < 0.5].max()
        assert top / base == pytest.approx(tapers[b], rel=1e-6)


def _as_objects(doc):
    """``doc`` with every JsonDict entry and every entry of JSON text rebuilt as the
    pygltflib object it stands for."""
    import copy

    import pygltflib as gl

    from leafwind._gltf import JsonDict, JsonList

    def objs(cls, entries):
        if type(entries) is JsonList:  # its text parsed, runs split into entries
            entries = entries.entries()
        return [cls(**d) if type(d) is JsonDict else d for d in entries]

    out = copy.copy(doc)
    out.accessors = objs(gl.Accessor, doc.accessors)
    out.bufferViews = objs(gl.BufferView, doc.bufferViews)
    out.nodes = objs(gl.Node, doc.nodes)
    out.animations = []
    for a in doc.animations:
        channels = [gl.AnimationChannel(sampler=c["sampler"],
                                        target=gl.AnimationChannelTarget(**c["target"]))
                    if type(c) is JsonDict else c for c in a.channels.entries()]
        out.animations.append(replace(a, channels=channels,
                                      samplers=objs(gl.AnimationSampler, a.samplers)))
    return out


@pytest.mark.parametrize("options", [{"tolerance": 1e-3}, {"loop": False}])
def test_json_entries_write_the_bytes_of_pygltflib_objects(options):
    """The accessors, buffer views, nodes, samplers and channels are JsonDicts or their
    JSON text: their JSON is byte for byte that of the pygltflib objects (field order, false
    and 0 kept), static node properties set after the node included."""
    from leafwind._gltf import GltfPacker, JsonDict, JsonRun
    from leafwind.export.gltf import scene_packer

    # Calm air on a twig: some channels are static (set on the node, not animated).
    sc = scene(seed=3, duration=1.0, fps=12.0, wind={"speed": 0.0},
               layout={"kind": "twig", "pairs": 2})
    doc, _, _, _ = scene_packer(sc, texture_resolution=16, **options)._finish(embed=True,
                                                                               stem="")
    kinds = {type(n) for n in doc.nodes}
    assert {JsonDict, JsonRun} <= kinds  # leaf frames as JSON text, nodes set as dicts
    assert any(type(n) is JsonDict and "translation" in n and "mesh" in n
               for n in doc.nodes)  # a static lamina
    assert GltfPacker._json(doc) == GltfPacker._json(_as_objects(doc))


def _emit_leaf_by_leaf(p, anim, t32, nodes, lo, prepared, stored, inp):
    """The reference for ``_emit_chunk``: ``_emit`` on each leaf's channels in turn."""
    from leafwind.export.gltf import _emit

    for j in range(len(stored[0])):
        for (first, path, values, (static, _), is_rot), v32 in zip(prepared, stored,
                                                                  strict=True):
            node = first + lo + j
            if inp is None and not static[j]:
                inp = p.add_accessor(t32, minmax=True, dedupe=True)
            _emit(p, anim, t32, nodes[node], node, path, values[j], bool(static[j]), None,
                  is_rot, v32[j], inp)
    return inp


@pytest.mark.parametrize("every", [0, 3, 1])
def test_chunk_of_channels_at_once_writes_the_bytes_of_one_at_a_time(monkeypatch, every):
    """A chunk's channels emitted as one accessor run (every key kept) give the bytes of
    emitting them one by one, with none, some or all channels static (forced: every
    ``every``-th channel of each kind), over several chunks."""
    import leafwind.export.gltf as g

    real_static = g._static

    def static(values):
        out = real_static(values)
        if every:
            out[::every] = True
        return out

    monkeypatch.setattr(g, "_static", static)
    sc = scene(seed=4, duration=0.5, fps=12.0, layout={"kind": "twig", "pairs": 4})
    fast = gltf_bytes(sc, texture_resolution=16, leaves_per_chunk=3)
    monkeypatch.setattr(g, "_emit_chunk", _emit_leaf_by_leaf)
    assert gltf_bytes(sc, texture_resolution=16, leaves_per_chunk=3) == fast


def test_painted_texture_is_kept_per_scene_and_a_texture_file_read_again(tmp_path):
    """An export paints a scene's texture once per resolution (the scene never changes);
    a leaf.texture file is read at each export, so an edit on disk shows in the next."""
    import io

    from PIL import Image

    from leafwind.export._bake import _leaf_texture_png, _png

    sc = SCENES["twig"]()
    first = _leaf_texture_png(sc, 32)
    assert _leaf_texture_png(sc, 32) is first
    assert first == _png(sc.leaf_texture("upper", resolution=32))   # what painting gives
    assert _leaf_texture_png(sc, 64) != first

    path = tmp_path / "skin.png"
    sc = Scene(parse_scene_config({"leaf": {"texture": "skin.png"}}), base_dir=tmp_path)
    pngs = []
    for colour in ((200, 30, 30, 255), (30, 200, 30, 255)):
        Image.new("RGBA", (8, 8), colour).save(path)
        pngs.append(_leaf_texture_png(sc, 32))
        assert np.asarray(Image.open(io.BytesIO(pngs[-1])))[0, 0].tolist() == list(colour)
    assert pngs[0] != pngs[1]


@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".usdc", ".usdz"])
def test_a_texture_file_that_fails_leaves_the_older_files(tmp_path, suffix):
    """The procedural texture is painted beside the bake, a ``leaf.texture`` file read
    before it: a texture file that cannot be read is the export's error (a LeafwindError
    naming it, before the motion's work), and the files of the export before are left as
    they were, no temporaries beside."""
    from PIL import Image

    from leafwind.errors import LeafwindError

    if suffix.startswith(".usd"):
        pytest.importorskip("pxr")
    from leafwind.export.usd import save_usd

    save = save_usd if suffix.startswith(".usd") else save_gltf
    skin = tmp_path / "skin.png"
    Image.new("RGBA", (8, 8), (200, 30, 30, 255)).save(skin)
    sc = Scene(parse_scene_config({"leaf": {"texture": "skin.png"},
                                   "layout": {"kind": "canopy", "count": 20}}),
               base_dir=tmp_path)
    out = tmp_path / "out"
    save(out / f"s{suffix}", sc, duration=0.5, texture_resolution=16)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    skin.write_bytes(b"not a png any more")
    with pytest.raises(LeafwindError, match=r"skin\.png"):
        save(out / f"s{suffix}", sc, duration=0.5, texture_resolution=16)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_nearest_rigid_keeps_rotations_and_repairs_the_rest():
    """Rotations (to rounding) are kept as they are; a shear or a reflection becomes the
    nearest rotation (orthonormal, det 1), the translation kept."""
    from leafwind.motion import mat_from_quat

    rng = np.random.default_rng(1)
    m = mat_from_quat(rng.standard_normal((6, 4)))
    m[:, :3, 3] = rng.standard_normal((6, 3))
    bent = m.copy()
    bent[1, :3, :3] += 1e-3 * rng.standard_normal((3, 3))     # a shear
    bent[4, :3, 0] *= -1.0                                     # a reflection
    out = _nearest_rigid(bent)
    r = out[:, :3, :3]
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-14)
    np.testing.assert_array_equal(out[[0, 2, 3, 5]], bent[[0, 2, 3, 5]])
    np.testing.assert_array_equal(out[:, :3, 3], bent[:, :3, 3])
    assert np.abs(r[1] - m[1, :3, :3]).max() < 1e-2
