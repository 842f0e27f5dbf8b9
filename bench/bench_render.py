"""Render benchmarks: CPU time per frame with GPU motion vs leaf count, animated vs static,
and the render job's wall time vs render-only and encode-only (same run, ratios)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np


def _scene(n: int):
    from leafwind.scene import Scene

    sc = Scene.default()
    return sc if n == 1 else sc.with_(layout={"kind": "canopy", "count": n})


def _cpu_per_frame(r, frames: int) -> float:
    """CPU seconds this thread spends per frame on the motion side (the per-frame update:
    structural branch poses, uniforms, uploads), median over ``frames``; llvmpipe's own
    rasterising threads and the GPU work are excluded (thread time, and the frame is
    finished outside the timed part)."""
    r.render(0.0)
    per = []
    for i in range(frames):
        a = time.thread_time()
        r._update(i / 30)
        per.append(time.thread_time() - a)
        r.render_to_fbo(i / 30)
        r.ctx.finish()
    return float(np.median(per))


def _update_isolated(r, calls: int = 400) -> float:
    """Thread seconds of the per-frame update alone (median): leafwind's own CPU work for a
    frame with GPU motion, without the software rasteriser's synchronisation that a texture
    write after a finished frame costs on llvmpipe (asynchronous on a hardware GPU)."""
    per = []
    for i in range(calls):
        a = time.thread_time()
        r._update(i / 30)
        per.append(time.thread_time() - a)
    return float(np.median(per))


def _fps_pair(r, frames: int) -> tuple[float, float]:
    """Frames per second animated and static, interleaved frame by frame (medians), so
    the machine's drift affects both alike."""
    r.render(0.0)
    anim, stat = [], []
    for i in range(frames):
        a = time.perf_counter()
        r.render((i + 1) / 30)
        anim.append(time.perf_counter() - a)
        a = time.perf_counter()
        r.render(0.0)
        stat.append(time.perf_counter() - a)
    return 1.0 / float(np.median(anim)), 1.0 / float(np.median(stat))


def run(quick: bool = False) -> list[dict]:
    from leafwind.export.video import open_sink
    from leafwind.render import Renderer, create_context
    from leafwind.render.job import render_video

    ctx = create_context()
    rows: list[dict] = []
    frames = 9 if quick else 41
    size = (320, 180)
    base = None
    for n in (1_000, 10_000, 100_000):
        r = Renderer(_scene(n), size=size, samples=0, shadow_size=1024, ctx=ctx)
        cpu = _cpu_per_frame(r, frames)
        iso = _update_isolated(r)
        base = (cpu, iso) if base is None else base
        rows.append({"bench": "cpu_per_frame_gpu_motion", "leaves": n,
                     "structural_branches": int((r._struct_pos >= 0).sum()),
                     "cpu_ms": 1e3 * cpu, "ratio_vs_1k": cpu / base[0],
                     "update_us_isolated": 1e6 * iso, "isolated_ratio_vs_1k": iso / base[1],
                     "lod_leaves": r.stats.lod_leaves, "triangles": r.triangles_per_frame})
    r = Renderer(_scene(10_000), size=size, samples=0, shadow_size=1024, ctx=ctx)
    anim, stat = _fps_pair(r, frames)
    rows.append({"bench": "animated_vs_static", "leaves": 10_000, "fps_animated": anim,
                 "fps_static": stat, "ratio": anim / stat})
    # The job: wall time vs render-only and encode-only, 1280x720 default scene. Like for
    # like: render-only is everything the job does but encode (its own context, renderer
    # and texture set-up, every frame rendered and read back); encode-only streams the
    # same number of frames to ffmpeg.
    sc = _scene(1)
    dur = 1.0 if quick else 3.0
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "b.mp4"
        a = time.perf_counter()
        res = render_video(sc, out, duration=dur, size=(1280, 720))
        wall = time.perf_counter() - a
        n = res.frames
        a = time.perf_counter()
        own = create_context()
        r = Renderer(sc, size=(1280, 720), ctx=own)
        imgs = [r.render(i / 30) for i in range(n)]
        render_only = time.perf_counter() - a
        own.release()
        a = time.perf_counter()
        with open_sink(Path(d) / "e.mp4", (1280, 720), 30) as sink:
            for img in imgs:
                sink.write(img)
        encode_only = time.perf_counter() - a
        del imgs
    rows.append({"bench": "demo_job", "frames": n, "wall_s": wall, "render_only_s": render_only,
                 "encode_only_s": encode_only,
                 "wall_vs_max": wall / max(render_only, encode_only)})
    ctx.release()
    return [{k: (float(v) if isinstance(v, np.floating) else v) for k, v in r.items()}
            for r in rows]
