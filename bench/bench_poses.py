"""Pose update: ns per leaf per frame, as a ratio to ``np.copyto`` of the same output.

Rows: the leaves' local motion (eqs. (9)-(13) + the local transform) and the full world
pose (branch sway · attachment · local), for a procedural canopy of n leaves, over a block
of frames sized so that the output stays near 64 MB. Target: local ≤ 5× the write.
"""

from __future__ import annotations

import numpy as np

from bench._timing import interleaved_min
from leafwind.motion import Wind, build_rig, canopy


def run(quick: bool = False) -> list[dict]:
    sizes = [1_000, 10_000, 100_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    rows = []
    for n in sizes:
        frames = max(1, min(64, 500_000 // n))
        times = np.arange(frames) / 30.0
        rig = build_rig(canopy(n, rng=0), wind=Wind.preset("breeze"), rng=0)
        out = np.empty((n, frames, 4, 4))
        src = np.ones_like(out)
        fns = {
            "write": lambda out=out, src=src: np.copyto(out, src),
            "local": lambda rig=rig, times=times: rig.leaves.evaluate(times),
            "world": lambda rig=rig, times=times: rig.poses(times),
        }
        best = interleaved_min(fns, repeats=2 if quick or n >= 1_000_000 else 4)
        for name in ("local", "world"):
            rows.append({
                "name": f"poses_{name}", "n": n, "frames": frames,
                "ns_per_leaf_frame": best[name] / (n * frames) * 1e9,
                "write_ns_per_leaf_frame": best["write"] / (n * frames) * 1e9,
                "ratio": best[name] / best["write"],
            })
    return rows
