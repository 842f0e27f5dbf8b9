"""The gust field's cost on the GPU path: frame time and pose-pass time with the field
against the old single travelling gust (``gust_length = inf``), same canopy, interleaved;
and the per-frame CPU time with the field against the leaf count.

Two fields: the default breeze's (4.9 m: a canopy a few metres wide spans a few lattice
nodes) and a fine one (0.3 m: every leaf and twig between two nodes, the worst case of
two gust reads per axis).
"""

from __future__ import annotations

import numpy as np

from bench.bench_render import SAME_TREE_BRANCHES, _interleaved_updates, _scene
from bench.bench_render import frame_seconds as _frame

FIELDS = {"single": float("inf"), "breeze": None, "fine": 0.3}


def _with_field(sc, length):
    return sc if length is None else sc.with_(wind={"gust_length": length})


def _interleaved_frames(renderers: dict, frames: int, pose_only: bool) -> dict[str, float]:
    """Median seconds per renderer, taking turns frame by frame (the first of each round
    rotating), so the machine's drift falls on each alike."""
    names = list(renderers)
    per: dict[str, list[float]] = {k: [] for k in names}
    for r in renderers.values():  # warm-up
        _frame(r, 0.0, pose_only)
    for i in range(frames):
        t = (i + 1) / 30
        for j in range(len(names)):
            k = names[(i + j) % len(names)]
            per[k].append(_frame(renderers[k], t, pose_only))
    return {k: float(np.median(v)) for k, v in per.items()}


def run(quick: bool = False) -> list[dict]:
    from leafwind.render import Renderer, create_context

    ctx = create_context()
    size = (320, 180)
    n = 2_000 if quick else 10_000
    frames = 9 if quick else 41
    base = _scene(n)
    rs = {name: Renderer(_with_field(base, length), size=size, samples=0, shadow_size=1024,
                         ctx=ctx) for name, length in FIELDS.items()}
    rows: list[dict] = []
    assert all(r.motion_used == "gpu" for r in rs.values())
    nodes = {k: len(r.rig.leaves.drives[0].gust_lattice) for k, r in rs.items()}
    for what, pose_only in (("frame", False), ("pose_pass", True)):
        sec = _interleaved_frames(rs, frames, pose_only)
        for name in ("breeze", "fine"):
            rows.append({"bench": f"field_{what}", "leaves": n, "field": name,
                         "lattice_nodes": nodes[name], "ms_field": 1e3 * sec[name],
                         "ms_single_gust": 1e3 * sec["single"],
                         "ratio": sec[name] / sec["single"]})
    for r in rs.values():
        r.release()
    # Per-frame CPU time with the field (GPU motion), 1k to 100k leaves, the same tree
    # (49 structural branches at every size): it must not grow with the leaves.
    sizes = (1_000, 10_000) if quick else (1_000, 10_000, 100_000)
    built = [Renderer(_with_field(_scene(k, SAME_TREE_BRANCHES), FIELDS["fine"]), size=size,
                      samples=0, shadow_size=1024, ctx=ctx) for k in sizes]
    upd = _interleaved_updates(built, 100 if quick else 400)
    for k, u in zip(sizes, upd, strict=True):
        rows.append({"bench": "field_cpu_per_frame", "leaves": k, "field": "fine",
                     "us_update": 1e6 * u, "ratio": u / upd[0]})
    for r in built:
        r.release()
    ctx.release()
    return rows
