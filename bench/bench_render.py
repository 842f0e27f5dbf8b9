"""Render benchmarks: CPU time per frame with GPU motion vs leaf count, animated vs static,
the filmic look's frame time vs the classic look's, flutter and bend vs the rigid leaves,
and the render job's wall time vs render-only and encode-only (same run, ratios)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

SIZES = (1_000, 10_000, 100_000)
# Main branches of the "same tree" series: the automatic rule's cap, so every size poses
# the 49 structural branches that 100k leaves get anyway and only the leaf count varies.
SAME_TREE_BRANCHES = 48


def _scene(n: int, branches: int | str | None = None):
    """The default scene with ``n`` leaves: a canopy (``branches`` main branches, None the
    automatic count) or, with ``branches`` a preset name, that Weber & Penn tree."""
    from leafwind.scene import Scene

    sc = Scene.default()
    if n == 1:
        return sc
    if isinstance(branches, str):
        return sc.with_(layout={"kind": "tree", "preset": branches, "count": n})
    layout: dict = {"kind": "canopy", "count": n}
    if branches is not None:
        layout["branches"] = branches
    return sc.with_(layout=layout)


def _interleaved_updates(renderers: list, rounds: int, *, after_frame: bool = False) -> list[float]:
    """Median thread seconds of ``Renderer._update`` (the per-frame CPU work with GPU motion:
    structural branch poses, the branch texture and buffer writes) for each renderer.

    The renderers take turns, one call each per round, the first of each round rotating,
    so the machine's drift (shared cores, frequency, another process) falls on every
    renderer alike; medians per renderer. Thread time: llvmpipe's rasterising threads are
    not counted. With ``after_frame`` each timed update follows a finished frame of its own
    renderer (rendered and waited for outside the timed part), so the texture write waits
    for llvmpipe's texture sync, a cost of software rendering (asynchronous on a GPU).
    """
    for r in renderers:  # warm-up: kernels compiled, buffers touched
        r._update(0.0)
        if after_frame:
            r.render(0.0)
    per: list[list[float]] = [[] for _ in renderers]
    k = len(renderers)
    for i in range(rounds):
        t = (i + 1) / 30
        for j in range(k):
            idx = (i + j) % k
            r = renderers[idx]
            if after_frame:
                r.render_to_fbo(t)
                r.ctx.finish()
            a = time.thread_time()
            r._update(t)
            per[idx].append(time.thread_time() - a)
    return [float(np.median(p)) for p in per]


def _cpu_rows(ctx, size: tuple[int, int], quick: bool) -> list[dict]:
    """Per-frame CPU time with GPU motion at 1k, 10k, 100k leaves, three trees:

    - ``same_tree``: canopy with ``branches=48``, 49 structural branches at every size, so
      the ratio to 1k measures what the leaf count alone costs (the target's figure);
    - ``cornus_walteri``: the Weber & Penn preset, whose ``count`` changes the twigs only,
      so its structural branches (trunk and branch segments) are the same at every size;
    - ``default_canopy``: the automatic branch count (14, 42, 49 structural branches), whose
      ratio also carries the extra branches.

    All nine renderers are built first and updated round-robin in one loop.
    """
    from leafwind.render import Renderer

    trees = {"same_tree": SAME_TREE_BRANCHES, "cornus_walteri": "cornus-walteri",
             "default_canopy": None}
    built = [(tree, n, Renderer(_scene(n, b), size=size, samples=0, shadow_size=1024, ctx=ctx))
             for tree, b in trees.items() for n in SIZES]
    rs = [r for _, _, r in built]
    iso = _interleaved_updates(rs, 100 if quick else 600)
    # After a finished frame: the fixed trees only (each round renders every size once).
    same = [i for i, (tree, _, _) in enumerate(built) if tree != "default_canopy"]
    after = dict(zip(same, _interleaved_updates([rs[i] for i in same], 9 if quick else 41,
                                                after_frame=True), strict=True))
    rows: list[dict] = []
    for i, (tree, n, r) in enumerate(built):
        base = next(j for j, (t2, n2, _) in enumerate(built) if t2 == tree and n2 == SIZES[0])
        row = {"bench": "cpu_per_frame_gpu_motion", "tree": tree, "leaves": n,
               "structural_branches": int((r._struct_pos >= 0).sum()),
               "update_us_isolated": 1e6 * iso[i], "ratio_vs_1k": iso[i] / iso[base]}
        if i in after:
            row["update_ms_after_frame"] = 1e3 * after[i]
            row["after_frame_ratio_vs_1k"] = after[i] / after[base]
        row.update(lod_leaves=r.stats.lod_leaves, triangles=r.triangles_per_frame)
        rows.append(row)
    # What one structural branch costs: the same 1k leaves on 49 vs 14 structural branches.
    (a, na), (b, nb) = ((iso[i], rows[i]["structural_branches"]) for i, (tree, n, _)
                        in enumerate(built) if n == SIZES[0] and tree != "cornus_walteri")
    per_branch = (a - b) / (na - nb)
    rows.append({"bench": "update_per_branch", "leaves": SIZES[0],
                 "ns_per_branch": 1e9 * per_branch, "fixed_us": 1e6 * (b - nb * per_branch)})
    return rows


def _fps_pair(anim_r, static_r, frames: int) -> tuple[float, float]:
    """Frames per second animated and static, interleaved frame by frame (medians), so
    the machine's drift affects both alike.

    Animated: the GPU-motion renderer at a new time each frame (the per-frame update,
    the noise evaluated in the vertex shader). Static: the same leaves in the same pose
    (the CPU path's world matrices for that time, uploaded before the clock starts),
    drawn by the plain instanced program with no update and no noise: a scene with no
    motion at all. Both draw the same frame, so the ratio is the cost of the motion.
    """
    anim, stat = [], []
    update = static_r._update
    for i in range(frames + 1):
        t = (i + 1) / 30
        a = time.perf_counter()
        anim_r.render(t)
        da = time.perf_counter() - a
        update(t)  # pose the static scene (not timed)
        static_r._update = lambda _t: None
        try:
            a = time.perf_counter()
            static_r.render(t)
            ds = time.perf_counter() - a
        finally:
            static_r._update = update
        if i:  # the first pair warms both up
            anim.append(da)
            stat.append(ds)
    return 1.0 / float(np.median(anim)), 1.0 / float(np.median(stat))


def _look_rows(ctx, quick: bool) -> list[dict]:
    """Frame time of the filmic look against the classic one (``Look.classic()``: the
    shading before it), same scene, same camera, 1280x720, 4x MSAA, shadows: the single
    leaf and a 500-leaf canopy. Frames interleaved (filmic, classic, in turn, the first
    of each round alternating), each to ``ctx.finish()``; medians."""
    from leafwind.render import Look, Renderer

    rows = []
    frames = 5 if quick else 21
    for name, n in (("single_leaf", 1), ("canopy_500", 500)):
        sc = _scene(n)
        rs = {style: Renderer(sc, size=(1280, 720), samples=4, shadow_size=2048, ctx=ctx,
                              look=Look() if style == "filmic" else Look.classic())
              for style in ("filmic", "classic")}
        times: dict[str, list[float]] = {k: [] for k in rs}
        order = list(rs)
        for i in range(frames + 1):
            t = (i + 1) / 30
            for k in order:
                a = time.perf_counter()
                rs[k].render_to_fbo(t)
                ctx.finish()
                if i:  # the first round warms both up
                    times[k].append(time.perf_counter() - a)
            order.reverse()
        f, c = (float(np.median(times[k])) for k in ("filmic", "classic"))
        rows.append({"bench": "look_frame", "scene": name, "filmic_ms": 1e3 * f,
                     "classic_ms": 1e3 * c, "ratio": f / c,
                     "triangles": rs["filmic"].triangles_per_frame,
                     "mid_leaves": rs["filmic"].stats.mid_leaves})
        for r in rs.values():
            r.release()
    return rows


def frame_seconds(r, t: float, pose_only: bool = False) -> float:
    """Seconds to ``ctx.finish()`` of one frame at ``t`` (or of the GPU pose pass alone)."""
    a = time.perf_counter()
    if pose_only:
        r._bind()
        r._pose_pass(t)
    else:
        r.render_to_fbo(t)
    r.ctx.finish()
    return time.perf_counter() - a


def _frame_pair(a_r, b_r, frames: int, *, pose_only: bool = False) -> tuple[float, float]:
    """Median seconds a frame (drawn and finished, no read-back) of two renderers, frame
    by frame in turn, the first of each pair alternating, after one warm-up pair.
    ``pose_only``: the GPU pose pass alone (every leaf's and twig's matrices)."""
    ta, tb = [], []
    order = [(a_r, ta), (b_r, tb)]
    for i in range(frames + 1):
        t = (i + 1) / 30
        for r, acc in order:
            dt = frame_seconds(r, t, pose_only)
            if i:
                acc.append(dt)
        order.reverse()
    return float(np.median(ta)), float(np.median(tb))


def flutter_rows(ctx, size: tuple[int, int], frames: int, sizes=(1, 10_000)) -> list[dict]:
    """GPU-path frame time with flutter and bend (the pose pass's F and bend parameters,
    the vertex shader's bend of every lamina vertex) against the same scene's rigid leaves
    (``[motion] flutter = 0, bend = 0``: today's motion), interleaved frame by frame."""
    from leafwind.render import Renderer

    rows = []
    for n in sizes:
        sc = _scene(n)
        on = Renderer(sc, size=size, samples=0, shadow_size=1024, ctx=ctx)
        off = Renderer(sc.with_(motion={"flutter": 0.0, "bend": 0.0}), size=size, samples=0,
                       shadow_size=1024, ctx=ctx)
        try:
            a, b = _frame_pair(on, off, frames)
            pa, pb = _frame_pair(on, off, 4 * frames, pose_only=True)
            rows.append({"bench": "flutter_bend_vs_rigid", "leaves": n,
                         "ms_flutter": 1e3 * a, "ms_rigid": 1e3 * b, "ratio": a / b,
                         "pose_pass_us_flutter": 1e6 * pa, "pose_pass_us_rigid": 1e6 * pb,
                         "pose_pass_ratio": pa / pb,
                         "motion": on.motion_used, "triangles": on.triangles_per_frame})
        finally:
            on.release()
            off.release()
    return rows


def run(quick: bool = False) -> list[dict]:
    from leafwind.export.video import open_sink
    from leafwind.render import Renderer, create_context
    from leafwind.render.job import render_video

    ctx = create_context()
    frames = 9 if quick else 41
    size = (320, 180)
    rows = _cpu_rows(ctx, size, quick)
    rows += _look_rows(ctx, quick)
    sc = _scene(10_000)
    r = Renderer(sc, size=size, samples=0, shadow_size=1024, ctx=ctx)
    rs = Renderer(sc, size=size, samples=0, shadow_size=1024, ctx=ctx, motion="cpu")
    anim, stat = _fps_pair(r, rs, frames)
    rows.append({"bench": "animated_vs_static", "leaves": 10_000, "fps_animated": anim,
                 "fps_static": stat, "ratio": anim / stat})
    rows += flutter_rows(ctx, size, frames)
    # Free the canopies (and the shared context's rasteriser threads) before timing the
    # job: left alive, they cost the job ~10 % (its own context runs beside them).
    r.release()
    rs.release()
    ctx.release()
    import gc

    gc.collect()
    # The job: wall time vs render-only and encode-only, 1280x720 default scene. Like for
    # like: render-only is everything the job does but encode (its own context, renderer
    # and texture set-up, every frame rendered and read back); encode-only streams the
    # same number of frames to ffmpeg.
    # Five rounds, job / render-only / encode-only in turn, the best of each: the
    # machine's drift (a second apart, the same work varies by 20 %) falls on all three.
    sc = _scene(1)
    dur = 1.0 if quick else 3.0
    walls, renders, encodes = [], [], []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(1 if quick else 5):
            a = time.perf_counter()
            res = render_video(sc, Path(d) / "b.mp4", duration=dur, size=(1280, 720))
            walls.append(time.perf_counter() - a)
            n = res.frames
            a = time.perf_counter()
            own = create_context()
            r = Renderer(sc, size=(1280, 720), ctx=own)
            imgs = [r.render(i / 30) for i in range(n)]
            renders.append(time.perf_counter() - a)
            own.release()
            a = time.perf_counter()
            with open_sink(Path(d) / "e.mp4", (1280, 720), 30) as sink:
                for img in imgs:
                    sink.write(img)
            encodes.append(time.perf_counter() - a)
            del imgs
    wall, render_only, encode_only = min(walls), min(renders), min(encodes)
    rows.append({"bench": "demo_job", "frames": n, "wall_s": wall, "render_only_s": render_only,
                 "encode_only_s": encode_only,
                 "wall_vs_max": wall / max(render_only, encode_only),
                 # The same ratio round by round (each round's three a few seconds
                 # apart), the median: less at the mercy of one quiet moment.
                 "wall_vs_max_rounds": float(np.median(
                     [w / max(r_, e) for w, r_, e in zip(walls, renders, encodes,
                                                      strict=True)])),
                 # No overlap at all: what a machine whose cores the renderer already
                 # fills (llvmpipe on 2 cores) can at best approach.
                 "serial_vs_max": (render_only + encode_only) / max(render_only, encode_only)})
    return [{k: (float(v) if isinstance(v, np.floating) else v) for k, v in r.items()}
            for r in rows]
