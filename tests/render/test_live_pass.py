"""The web page's pose pass (``LIVE``: the live wind's uniforms) at the exported wind is the
native pose pass: run through moderngl on this machine's driver with the ratios at 1 and no
change of direction, the leaves' lamina and petiole matrices and the blades' bend equal the
plain program's, and the lamina's equal ``Rig.poses`` (the structural and twig passes'
equality is in test_struct_pass.py and the browser tests)."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.export.web import web_payload
from leafwind.render import shaders as S
from leafwind.scene import Scene

T = 2.37


@pytest.fixture(scope="module")
def twig():
    return Scene.default().with_(layout={"kind": "twig"})


def _leaf_pass(ctx, scene, payload, t, live):
    import moderngl

    a = payload.arrays
    h = payload.header
    rig = scene.rig
    tw = a["twig_index"]
    twig_world = rig.branches.poses(np.array([t]))[tw, 0]   # the twig pass's output
    cols = np.ascontiguousarray(twig_world.transpose(0, 2, 1), np.float32)
    textures = [ctx.texture((4 * tw.size, 1), 4, cols.tobytes(), dtype="f4"),
                ctx.texture(a["noise_exported"].shape[1::-1], 2, a["noise_exported"].tobytes(),
                            dtype="f4"),
                ctx.texture((a["chan_exported"].shape[0], 1), 4, a["chan_exported"].tobytes(),
                            dtype="f4")]
    for unit, tex in enumerate(textures):
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        tex.use(unit)
    names = ["PART_LEAF"] + (["FLUTTER"] if h["flutter"] else []) + (["LIVE"] if live else [])
    out_names = [f"tf_c{i}" for i in range(4)] + [f"tf_p{i}" for i in range(4)] + \
        (["tf_bend"] if h["flutter"] else [])
    prog = ctx.program(vertex_shader=S.source("pose.vert", "glsl330", *names), varyings=out_names)
    for name, unit in (("u_twig_tex", 0), ("u_noise", 1), ("u_chan", 2), ("u_noise_prev", 1),
                       ("u_chan_prev", 2)):
        prog[name].value = unit
    prog["u_twigs_per_row"].value = tw.size
    prog["u_time"].value = t
    for name, val in zip(("common", "cw", "gust", "gw", "gk"), h["wind"]["leaf_mix"],
                         strict=True):
        if "u_leaf_" + name in prog:
            prog["u_leaf_" + name].value = tuple(val)
    if h["flutter"]:
        prog["u_flutter_lag"].value = h["flutter_lag"]
        prog["u_flutter_step"].value = h["flutter_step"]
    if live:
        v = h["wind"]["speed"]
        prog["u_live_leaf"].value = (1.0, 1.0, np.pi / 2, 1.0)
        prog["u_live_curl"].value = 1.0
        prog["u_live_branch"].value = (1.0, v, v, 1.0)
        prog["u_live_dir"].value = (0.0, 0.0, 0.0)
    attrs = ["i_att0", "i_att1", "i_att2", "i_amp", "i_disp", "i_chan", "i_off", "i_gust"]
    fmt = " ".join(["4f"] * 7 + ["2f"])
    if h["flutter"]:
        attrs += ["i_fchan", "i_foff", "i_famp"]
        fmt += " 4f 4f 4f"
    bufs = [ctx.buffer(a["leaf_records"].tobytes()), ctx.buffer(a["leaf_pos"].tobytes())]
    content = [(bufs[0], fmt, *attrs)] + ([(bufs[1], "4f", "i_lpos")] if live else [])
    vao = ctx.vertex_array(prog, content, skip_errors=True)
    n = h["leaves"]
    out = ctx.buffer(reserve=n * h["leaf_stride"] * 16)
    fbo = ctx.simple_framebuffer((4, 4))
    fbo.use()
    try:
        vao.transform(out, mode=moderngl.POINTS, vertices=n)
        rec = np.frombuffer(out.read(), np.float32).reshape(n, h["leaf_stride"], 4)
    finally:
        for obj in (vao, prog, out, fbo, *bufs, *textures):
            obj.release()
    return rec


def test_live_at_the_exported_wind_is_the_native_pass(gl, twig):
    payload = web_payload(twig, presets=False, texture_size=16)
    plain = _leaf_pass(gl, twig, payload, T, live=False)
    live = _leaf_pass(gl, twig, payload, T, live=True)
    np.testing.assert_allclose(live, plain, rtol=0, atol=1e-6)
    # ... and the lamina's matrix is the CPU's world (the leaf's scale divided out).
    world = twig.rig.poses(np.array([T])).world[:, 0]
    lam = live[:, 0:4].transpose(0, 2, 1).astype(np.float64)
    lam[:, :3, :3] /= twig.leaf_scale[:, None, None]
    assert np.abs(lam - world).max() < 1e-5
    if payload.header["flutter"]:
        assert np.abs(live[:, 8, :2]).max() > 0  # the blades bend: the FLUTTER outputs ran
