"""Pose update: ns per leaf per frame, as a ratio to ``np.copyto`` of the same output.

Rows, for a procedural canopy of n leaves over a block of frames (output ≤ ~64 MB):

- ``poses_update``: the pose update proper, ``Rig.world(times, out=buf)``: every leaf's
  world transform (branch sway · attachment · local, branches included) written into a
  reused (n, T, 4, 4) float64 buffer: the same array ``np.copyto`` writes. Target ≤ 5×.
- ``poses_update_1thread``: the same in one thread (the default uses up to 8 workers).
- ``poses_update_numpy``: the numpy engine (``jit=False``, the fallback without numba).
- ``poses_update_f32trig``: ``trig="single"`` (float32 sin/cos on the numpy path; the
  compiled kernel is float64-accurate either way).
- ``poses_update_flutter``: the same rig with flutter and bend (``world · F``, the
  default of a scene; the rows above are the paper's rigid leaves), in one thread, with
  its ratio to ``poses_update_1thread`` as ``vs_rigid``.

The compiled kernels are compiled (or loaded from numba's cache) in the warm-up call,
which is not timed.
- ``poses_local`` / ``poses_world``: ``LeafSet.evaluate`` and ``Rig.poses`` (everything the
  poses.npz contract holds: noise, angles, displacements, local, base, world), for reference.
"""

from __future__ import annotations

import numpy as np

from bench._timing import interleaved_min
from leafwind.motion import FlutterParams, Rig, Wind, build_rig, canopy
from leafwind.motion.engine import WorldPoseEngine
from leafwind.motion.flutter import build_flutter


def run(quick: bool = False) -> list[dict]:
    sizes = [1_000, 10_000, 100_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    rows = []
    for n in sizes:
        frames = max(1, min(64, 500_000 // n))
        times = np.arange(frames) / 30.0
        rig = build_rig(canopy(n, rng=0), wind=Wind.preset("breeze"), rng=0)
        out = np.empty((n, frames, 4, 4))
        src = np.ones_like(out)
        one = WorldPoseEngine(rig, threads=1)
        nojit = WorldPoseEngine(rig, jit=False)
        fl_rig = Rig(rig.branches, rig.leaves, rig.branch_index, rig.attachment,
                     build_flutter(n, FlutterParams(), speed=4.5, pivot=0.035, rng=0))
        fl_one = WorldPoseEngine(fl_rig, threads=1)
        fns = {
            "write": lambda out=out, src=src: np.copyto(out, src),
            "local": lambda rig=rig, times=times: rig.leaves.evaluate(times),
            "world": lambda rig=rig, times=times: rig.poses(times),
            "update": lambda rig=rig, times=times, out=out: rig.world(times, out=out),
            "update_1thread": lambda one=one, times=times, out=out: one.world(times, out=out),
            "update_flutter": lambda e=fl_one, times=times, out=out: e.world(times, out=out),
            "update_numpy": lambda e=nojit, times=times, out=out: e.world(times, out=out),
            "update_f32trig": lambda rig=rig, times=times, out=out: rig.world(
                times, out=out, trig="single"),
        }
        best = interleaved_min(fns, repeats=2 if quick or n >= 1_000_000 else 4)
        for name in ("update", "update_1thread", "update_flutter", "update_numpy",
                     "update_f32trig", "local", "world"):
            rows.append({
                "name": f"poses_{name}", "n": n, "frames": frames,
                "ns_per_leaf_frame": best[name] / (n * frames) * 1e9,
                "write_ns_per_leaf_frame": best["write"] / (n * frames) * 1e9,
                "ratio": best[name] / best["write"],
            })
        rows[-5]["vs_rigid"] = best["update_flutter"] / best["update_1thread"]
    return rows + run_bake(quick)


def run_bake(quick: bool = False) -> list[dict]:
    """Baking every array against the pose update, per leaf-key (same run, interleaved,
    best of 3): ``Rig.world(times, out=buf)`` is 1.

    - ``bake_poses``: ``Scene.poses`` (``Rig.poses``: noise, angles, displacements, local,
      base, world, branch frames; compiled, fresh arrays each call);
    - ``bake_poses_numpy``: the same with ``jit=False``, the numpy reference (what
      ``Scene.poses`` cost before the compiled pass);
    - ``bake_file`` / ``bake_file_f32``: ``poses_arrays`` (the arrays ``leafwind poses``
      writes, filled block by block), float64 and ``dtype="float32"``.
    """
    from leafwind.scene import Scene
    from leafwind.scene.config import parse_scene_config
    from leafwind.scene.poses_file import poses_arrays

    cases = [(2_000, 10.0)] if quick else [(2_000, 10.0), (20_000, 1.0)]
    rows = []
    for n, duration in cases:
        sc = Scene(parse_scene_config({"duration": duration, "fps": 30.0,
                                       "layout": {"kind": "canopy", "count": n}}))
        rig = sc.rig
        times = np.arange(round(duration * 30.0) + 1) / 30.0
        out = np.empty((n, times.size, 4, 4))
        fns = {
            "world": lambda rig=rig, t=times, out=out: rig.world(t, out=out),
            "poses": lambda sc=sc, t=times: sc.poses(t),
            "poses_numpy": lambda sc=sc, t=times: sc.poses(t, jit=False),
            "file": lambda sc=sc, t=times: poses_arrays(sc, t),
            "file_f32": lambda sc=sc, t=times: poses_arrays(sc, t, dtype="float32"),
        }
        best = interleaved_min(fns, repeats=1 if quick else 3)
        lk = n * times.size
        for name in ("world", "poses", "poses_numpy", "file", "file_f32"):
            rows.append({"name": f"bake_{name}", "n": n, "frames": int(times.size),
                         "ns_per_leaf_frame": best[name] / lk * 1e9,
                         "x_world": best[name] / best["world"]})
    return rows
