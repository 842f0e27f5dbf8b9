"""``python -m bench.gpu_fps``: frames per second for big canopies at 1920×1080.

The figure the render issue asks of a GPU machine (10^5 and 10^6 leaves), as one short
script: for each leaf count it builds the canopy, then renders interleaved frames with
the motion on the GPU (the pose pass) and, as the same-run baseline, with the CPU
reference path (every leaf's matrices computed by ``leafwind.motion`` and uploaded each
frame). Each frame is timed to ``ctx.finish()`` ("draw", what a viewer shows) and, in
separate frames, with the read-back a video needs ("draw + read"). Medians of the
interleaved frames; set-up (scene, renderer, first frame) is reported apart.

Triangles per frame are reported with the three levels of detail (full, middle, card)
and without the middle one (``mid_pixels=0``: those leaves drawn in full), from the
renderers' level-of-detail split; ``--triangles-only`` reports just these, without
timing a frame, so they can be taken on any machine with an OpenGL context (llvmpipe).

Not one of ``python -m bench``'s suites: on a CPU renderer (llvmpipe) 10^6 leaves take
seconds a frame. Run it where a GPU is, e.g.::

    python -m bench.gpu_fps --json out/gpu_fps.json
    python -m bench.gpu_fps --leaves 1000 --frames 3   # a quick check anywhere
    python -m bench.gpu_fps --leaves 1000 10000 --triangles-only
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


def measure(n: int, size: tuple[int, int], frames: int, quality: str, ctx, *,
            triangles_only: bool = False) -> dict:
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
        # Without the middle level of detail: no frame drawn, only the split and counts.
        a = time.perf_counter()
        flat = Renderer(sc, size=size, samples=samples, shadow_size=shadow, detail=detail,
                        ctx=ctx, motion="gpu", mid_pixels=0.0)
        out["setup_no_mid_s"] = time.perf_counter() - a
        out["triangles_no_mid"] = flat.triangles_per_frame
        out["full_leaves_no_mid"] = flat.stats.full_leaves
        flat.release()
        for motion in ("gpu", "cpu"):
            if triangles_only and motion == "cpu":
                continue
            a = time.perf_counter()
            rs[motion] = Renderer(sc, size=size, samples=samples, shadow_size=shadow,
                                  detail=detail, ctx=ctx, motion=motion)
            if not triangles_only:
                rs[motion].render(0.0)  # first frame: shader compile, uploads
                ctx.finish()
            out[f"setup_{motion}_s"] = time.perf_counter() - a
        # Where GPU motion fell back to the CPU, the ratio would compare CPU with CPU.
        g = rs["gpu"]
        out["gpu_motion_used"] = g.motion_used
        out["triangles"] = g.triangles_per_frame
        out["full_leaves"] = g.stats.full_leaves
        out["mid_leaves"] = g.stats.mid_leaves
        out["lod_leaves"] = g.stats.lod_leaves
        out["triangles_vs_no_mid"] = out["triangles"] / out["triangles_no_mid"]
        if triangles_only:
            return out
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
        if sc.rig.flutter is not None:  # flutter + bend against the rigid leaves, GPU path
            from bench.bench_render import _frame_pair

            rs["rigid"] = Renderer(sc.with_(motion={"flutter": 0.0, "bend": 0.0}), size=size,
                                   samples=samples, shadow_size=shadow, detail=detail,
                                   ctx=ctx, motion="gpu")
            fl, rigid = _frame_pair(rs["gpu"], rs["rigid"], frames)
            out["ms_gpu_flutter_draw"] = 1e3 * fl
            out["ms_gpu_rigid_draw"] = 1e3 * rigid
            out["flutter_vs_rigid_draw"] = fl / rigid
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
    ap.add_argument("--triangles-only", action="store_true",
                    help="report triangles per frame (with and without the middle level of "
                         "detail) without timing frames: no GPU needed")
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
        rows.append(measure(n, size, args.frames, args.quality, ctx,
                            triangles_only=args.triangles_only))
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
