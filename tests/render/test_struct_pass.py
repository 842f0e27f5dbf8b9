"""The structural branches posed on the GPU (pose_pass.vert's ``PART_STRUCT``, the pass the
web page runs): each branch walks its chain of structural parents, and the matrices equal
the CPU's ``branch_world`` (:meth:`BranchSet.poses`), through moderngl on this machine's
driver, so the native renderer could pose them the same way."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.motion.packed import pack_rig
from leafwind.render import shaders as S
from leafwind.scene import Scene

TIMES = (0.0, 0.37, 5.0, 123.4)


def _struct_pass(ctx, scene, times, *, per_row=None):
    """The GPU's structural poses ``(T, S, 4, 4)`` at ``times``; ``per_row`` branches a row
    of the record texture (default: all in one row, as far as it goes)."""
    import moderngl

    pk = pack_rig(scene)
    rec = pk.struct_records()
    n = rec.shape[0]
    per = n if per_row is None else per_row
    rows = -(-n // per)
    grid = np.zeros((rows * per, 8, 4), np.float32)
    grid[:n] = rec
    tex_rec = ctx.texture((8 * per, rows), 4, grid.tobytes(), dtype="f4")
    nc, width = pk.noise.shape[:2]
    tex_noise = ctx.texture((width, nc), 2, pk.noise.tobytes(), dtype="f4")
    tex_chan = ctx.texture((nc, 1), 4, pk.chan_info.tobytes(), dtype="f4")
    for t in (tex_rec, tex_noise, tex_chan):
        t.filter = (moderngl.NEAREST, moderngl.NEAREST)
    prog = ctx.program(vertex_shader=S.source("pose.vert", "glsl330", "PART_STRUCT"),
                       varyings=[f"tf_c{i}" for i in range(4)])
    vao = ctx.vertex_array(prog, [])
    out = ctx.buffer(reserve=n * 64)
    fbo = ctx.simple_framebuffer((4, 4))  # EGL without a surface has no default one
    fbo.use()
    tex_rec.use(1)
    tex_noise.use(2)
    tex_chan.use(3)
    for name, unit in (("u_struct_rec", 1), ("u_noise", 2), ("u_chan", 3),
                       ("u_noise_prev", 2), ("u_chan_prev", 3)):
        if name in prog:
            prog[name].value = unit
    for name, val in zip(("common", "cw", "gust", "gw", "gk"), pk.twig_mix, strict=True):
        if "u_twig_" + name in prog:
            prog["u_twig_" + name].value = tuple(float(v) for v in val)
    got = []
    try:
        for t in times:
            prog["u_time"].value = float(t)
            vao.transform(out, mode=moderngl.POINTS, vertices=n)
            got.append(np.frombuffer(out.read(), np.float32).reshape(n, 4, 4)
                       .transpose(0, 2, 1))
    finally:
        for obj in (vao, prog, out, fbo, tex_rec, tex_noise, tex_chan):
            obj.release()
    return pk, np.stack(got)


@pytest.fixture(scope="module")
def tree():
    return Scene.default().with_(layout={"kind": "canopy", "count": 300})


@pytest.mark.parametrize("per_row", [None, 3])
def test_struct_pass_matches_branch_world(gl, tree, per_row):
    pk, got = _struct_pass(gl, tree, TIMES, per_row=per_row)
    assert pk.struct_index.size >= 3  # a trunk, limbs: a chain to walk
    want = tree.rig.branches.poses(np.asarray(TIMES))[pk.struct_index].transpose(1, 0, 2, 3)
    span = float(np.ptp(tree.rig.branches.rest_world[:, :3, 3], axis=0).max())
    err = np.abs(got - want)
    assert np.isfinite(got).all()
    assert err[..., :3, :3].max() < 1e-5
    assert err[..., :3, 3].max() < 1e-5 * max(span, 1.0)
    # The branches sway: the poses differ between times (the check has teeth).
    assert np.abs(want[1] - want[0]).max() > 1e-4


def test_struct_chain_depth(tree):
    """Every structural branch's parent is structural (or the world): the chain the
    pass walks never leaves the set, and is shorter than the shader's bound."""
    pk = pack_rig(tree)
    rec = pk.struct_records()
    parent = np.rint(rec[:, 5, 2]).astype(int)
    assert ((parent >= -1) & (parent < np.arange(parent.size))).all()
    depth = np.zeros(parent.size, int)
    for b in range(parent.size):
        depth[b] = 0 if parent[b] < 0 else depth[parent[b]] + 1
    assert depth.max() < 256
    np.testing.assert_array_equal(pk.branch_parent[pk.struct_index][parent >= 0],
                                  pk.struct_index[parent[parent >= 0]])
