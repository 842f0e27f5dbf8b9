"""The static leaf glb (``leafwind mesh -o leaf.glb``): valid by the Khronos validator.

It is packed by the same :class:`leafwind._gltf.GltfPacker` as the animated export.
"""

from __future__ import annotations

import numpy as np
import pygltflib as gl

from leafwind.cli import main


def test_mesh_glb_is_valid_and_holds_the_leaf(tmp_path, validate, read_gltf, capsys):
    out = tmp_path / "leaf.glb"
    assert main(["mesh", "-o", str(out), "--texture-size", "64", "--fold", "10"]) == 0, \
        capsys.readouterr().err
    (report,) = validate(out)
    assert (report["errors"], report["warnings"]) == (0, 0), report["messages"][:5]
    f = read_gltf(out)
    assert f.doc.asset.version == "2.0"
    assert [f.doc.nodes[i].name for i in f.doc.scenes[0].nodes] == ["leaf"]
    assert len(f.doc.images) == 2 and all(im.bufferView is not None for im in f.doc.images)
    for mesh in f.doc.meshes:
        prim = mesh.primitives[0]
        pos = f.accessor(prim.attributes.POSITION)
        idx = f.accessor(prim.indices)[:, 0]
        assert idx.max() < len(pos)
        nrm = f.accessor(prim.attributes.NORMAL)
        np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-5)
        assert prim.mode == gl.TRIANGLES
