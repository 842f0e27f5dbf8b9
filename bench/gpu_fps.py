"""``python -m bench.gpu_fps``: frames per second for big canopies at 1920×1080.

The figure the render issue asks of a GPU machine (10^5 and 10^6 leaves), as one short
script: for each leaf count it builds the canopy, then renders interleaved frames with
the motion on the GPU (the pose pass) and, as the same-run baseline, with the CPU
reference path (every leaf's matrices computed by ``leafwind.motion`` and uploaded each
frame). Each frame is timed to ``ctx.finish()`` ("draw", what a viewer shows) and, in
separate frames, with the read-back a video needs ("draw + read"). Medians of the
interleaved frames; set-up (scene, renderer, first frame) is reported apart.

Not one of ``python -m bench``'s suites: on a CPU renderer (llvmpipe) 10^6 leaves take
seconds a frame. Run it where a GPU is, e.g.::

    python -m bench.gpu_fps --json out/gpu_fps.json
    python -m bench.gpu_fps --leaves 1000 --frames 3   # a quick check anywhere
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np


def _frame_seconds(r, t: float, read: bool) -> float:
    a = time.perf_counter()
    if read:
        r.render(t)
    else:
        r.render_to_fbo(t)
        r.ctx.finish()
    return time.perf_counter() - a


def measure(n: int, size: tuple[int, int], frames: int, quality: str, ctx) -> dict:
    from bench.bench_render import _scene
    from leafwind.render import Renderer
    from leafwind.render.job import QUALITY

    samples, shadow, detail = QUALITY[quality]
    a = time.perf_counter()
    sc = _scene(n)
    build_scene = time.perf_counter() - a
    out: dict = {"leaves": n, "size": f"{size[0]}x{size[1]}", "quality": quality,
                 "samples": samples, "scene_s": build_scene}
    rs: dict = {}
    try:
        for motion in ("gpu", "cpu"):
            a = time.perf_counter()
            rs[motion] = Renderer(sc, size=size, samples=samples, shadow_size=shadow,
                                  detail=detail, ctx=ctx, motion=motion)
            rs[motion].render(0.0)  # first frame: shader compile, uploads
            ctx.finish()
            out[f"setup_{motion}_s"] = time.perf_counter() - a
        # Where GPU motion fell back to the CPU, the ratio would compare CPU with CPU.
        out["gpu_motion_used"] = rs["gpu"].motion_used
        out["triangles"] = rs["gpu"].triangles_per_frame
        out["lod_leaves"] = rs["gpu"].stats.lod_leaves
        times: dict[str, list[float]] = {f"{m}_{k}": [] for m in rs for k in ("draw", "read")}
        order = list(rs)
        for i in range(frames + 2):  # the first two rounds warm up
            t = (i + 1) / 30
            for m in order:  # interleaved: drift falls on both alike
                times[f"{m}_draw"].append(_frame_seconds(rs[m], t, read=False))
                times[f"{m}_read"].append(_frame_seconds(rs[m], t + 0.5 / 30, read=True))
            order.reverse()  # and neither always goes first
        for k, v in times.items():
            out[f"fps_{k}"] = 1.0 / float(np.median(v[2:]))
        out["gpu_vs_cpu_motion_draw"] = out["fps_gpu_draw"] / out["fps_cpu_draw"]
        out["gpu_vs_cpu_motion_read"] = out["fps_gpu_read"] / out["fps_cpu_read"]
    finally:
        for r in rs.values():
            r.release()
    return out


def main(argv: list[str] | None = None) -> None:
    from rich.console import Console
    from rich.table import Table

    from leafwind.render import create_context
    from leafwind.render.context import renderer_name
    from leafwind.render.job import parse_size

    ap = argparse.ArgumentParser(prog="python -m bench.gpu_fps")
    ap.add_argument("--leaves", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=30, help="timed frames per path")
    ap.add_argument("--quality", default="normal", choices=("draft", "normal", "high"))
    ap.add_argument("--json", help="also write the rows here")
    args = ap.parse_args(argv)
    if args.frames < 1:
        ap.error(f"--frames must be at least 1, got {args.frames}")
    if any(n < 1 for n in args.leaves):
        ap.error(f"--leaves must be at least 1 each, got {args.leaves}")
    size = parse_size(args.size)
    console = Console()
    ctx = create_context()
    gl = renderer_name(ctx)
    console.print(f"OpenGL renderer: [bold]{gl}[/bold]")
    rows = []
    for n in args.leaves:
        console.print(f"{n} leaves …")
        rows.append(measure(n, size, args.frames, args.quality, ctx))
        table = Table("figure", "value")
        for k, v in rows[-1].items():
            table.add_row(k, f"{v:.3g}" if isinstance(v, float) else str(v))
        console.print(table)
    if args.json:
        meta = {"renderer": gl, "python": platform.python_version(),
                "machine": platform.machine(), "time": time.strftime("%Y-%m-%d %H:%M:%S")}
        p = Path(args.json)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
        console.print(f"wrote {p}")


if __name__ == "__main__":
    main()
