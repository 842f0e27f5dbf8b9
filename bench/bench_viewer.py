"""Viewer benchmark: the frame loop's CPU time per frame at 10k leaves (GPU motion).

The frame loop's own work is timed with ``thread_time`` of the loop's thread: the clock,
the worker poll, the cross-fade, leaf 0's plot samples, the renderer's per-frame update and
the whole imgui panel built to draw lists. The GL submission and llvmpipe's rasterising
are outside the timed part, as in ``bench_render``. Headless: an EGL context, imgui
without a window. The ratio is against the same loop on the single-leaf scene, same run.
"""

from __future__ import annotations

import time


def _loop_cpu(core, imgui, frames: int) -> float:
    from leafwind.viewer.app import build_panel

    core.tick(0.0)
    core.draw()
    cpu = 0.0
    for _ in range(frames):
        a = time.thread_time()
        t = core.tick(1 / 60)
        core.renderer._update(t)
        imgui.new_frame()
        build_panel(core, imgui, fps=60.0, show_help=True)
        imgui.render()
        cpu += time.thread_time() - a
        core.draw()
        core.renderer.ctx.finish()
    return cpu / frames


def run(quick: bool = False) -> list[dict]:
    from imgui_bundle import imgui

    from leafwind.render import create_context
    from leafwind.scene import Scene
    from leafwind.viewer.app import ViewerCore

    ctx = create_context()
    imgui.create_context()
    io = imgui.get_io()
    io.display_size = (640, 360)
    io.set_ini_filename("")
    io.fonts.get_tex_data_as_rgba32()  # build the font atlas (no window renderer here)
    frames = 20 if quick else 120
    rows: list[dict] = []
    base = None
    for n in (1, 10_000):
        sc = Scene.default()
        if n > 1:
            sc = sc.with_(layout={"kind": "canopy", "count": n})
        core = ViewerCore(sc, ctx, size=(320, 180), quality="draft")
        try:
            cpu = _loop_cpu(core, imgui, frames)
        finally:
            core.close()
        base = cpu if base is None else base
        rows.append({"bench": "viewer_frame_cpu", "leaves": n, "motion": "gpu",
                     "cpu_ms": 1e3 * cpu, "ratio_vs_1_leaf": cpu / base, "frames": frames})
    return rows
