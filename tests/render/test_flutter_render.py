"""The blade's bend in the vertex shader and the flutter in the pose pass: GPU = CPU."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.motion import bend_lamina
from leafwind.render import Renderer

WINDY = {"preset": "strong-breeze"}


_IDX = {"lamina": "_full_idx", "mid": "_mid_idx", "lod": "_lod_idx"}
# The canopy's 40 leaves at one level: the middle (no card) or the card (its default).
_LEVELS = {"mid": {"lod_pixels": 0.0, "mid_pixels": 1e9}, "lod": {}}


def _reference(r: Renderer, sc, t: float, mesh: str) -> np.ndarray:
    idx = getattr(r, _IDX[mesh])
    p = sc.rig.poses(np.array([t]))
    base, length, width = r.lamina_frame()
    return bend_lamina(r.lamina_meshes[mesh].positions, p.bend[idx, 0], base=base,
                       length=length, width=width)


@pytest.mark.parametrize("motion", ["gpu", "cpu"])
@pytest.mark.parametrize("layout,mesh", [(None, "lamina"),
                                         ({"kind": "canopy", "count": 40}, "mid"),
                                         ({"kind": "canopy", "count": 40}, "lod")])
def test_drawn_vertices_are_bend_lamina_of_the_cpu_poses(gl, scene, motion, layout, mesh):
    """Every level of detail's lamina vertices, as drawn, against the numpy reference."""
    sc = scene.with_(wind=WINDY) if layout is None else scene.with_(wind=WINDY, layout=layout)
    r = Renderer(sc, size=(32, 32), motion=motion, ctx=gl, samples=0, shadow_size=256,
                 **_LEVELS.get(mesh, {}))
    try:
        assert r.motion == motion
        idx = getattr(r, _IDX[mesh])
        assert idx.size > 0
        moved = 0.0
        for t in (0.0, 3.3, 7.1):
            got = r.lamina_vertices(t, mesh=mesh)
            ref = _reference(r, sc, t, mesh)
            assert got.shape == ref.shape == (idx.size, len(r.lamina_meshes[mesh].positions), 3)
            assert np.abs(got - ref).max() < 1e-4
            moved = max(moved, np.abs(ref - r.lamina_meshes[mesh].positions).max())
            if motion == "gpu":  # the pose pass's bend parameters, read where drawn
                bend = r.gpu_matrices(t)["bend"]
                np.testing.assert_allclose(bend, sc.rig.poses(np.array([t])).bend[:, 0],
                                           atol=1e-5)
        assert moved > 2e-3   # millimetres on a 9-cm blade: the deformation is there
    finally:
        r.release()


def test_rigid_leaves_draw_the_rest_lamina(gl, scene):
    sc = scene.with_(motion={"flutter": 0.0, "bend": 0.0})
    r = Renderer(sc, size=(32, 32), motion="gpu", ctx=gl, samples=0, shadow_size=256)
    try:
        assert sc.rig.flutter is None
        got = r.lamina_vertices(1.0)
        np.testing.assert_allclose(got[0], r.lamina_meshes["lamina"].positions, atol=1e-7)
        assert "bend" in r.gpu_matrices(1.0)
        assert not r.gpu_matrices(1.0)["bend"].any()
    finally:
        r.release()


def test_bend_and_flutter_change_the_picture_only_where_the_leaf_is(gl, scene):
    sc = scene.with_(wind=WINDY)
    on = Renderer(sc, size=(64, 48), ctx=gl, samples=0, shadow_size=256, shadows=False)
    off = Renderer(sc.with_(motion={"flutter": 0.0, "bend": 0.0}), size=(64, 48), ctx=gl,
                   samples=0, shadow_size=256, shadows=False)
    try:
        a = on.render(2.0).astype(int)
        b = off.render(2.0).astype(int)
        diff = np.abs(a - b).sum(-1) > 24
        assert diff.sum() > 10   # the blade curls and pitches
        saved, on._vaos = on._vaos, []
        try:
            bare = on.render(2.0).astype(int)   # sky and ground alone
        finally:
            on._vaos = saved
        plant = (np.abs(a - bare).sum(-1) > 6) | (np.abs(b - bare).sum(-1) > 6)
        # Where the two frames differ, one of them shows the plant there.
        assert not (diff & ~plant).any()
    finally:
        on.release()
        off.release()
