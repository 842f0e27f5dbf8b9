"""glTF export: µs per leaf-key, and as a ratio to computing the same poses.

For procedural canopies of n leaves, 2 s of keys at 30 fps (61 keys): the time to build the
whole ``.glb`` in memory (baking, quaternions, packing, JSON; the leaf texture at 64 px so
that it does not dominate small scenes), with and without key reduction, against
``Scene.poses`` at the same times (the floor: the export computes those transforms and more).

The ``export_mem`` row: a 2,000-leaf canopy over the default 10 s at 30 fps (301 keys),
with the peak of Python/numpy allocations during the export (tracemalloc, a separate run
from the timed one) as a ratio to the file's size: the leaves are baked in chunks, so the
peak is the output (held about twice while the file is joined) plus a bounded working set.
"""

from __future__ import annotations

import tracemalloc

from bench._timing import interleaved_min
from leafwind.export.gltf import gltf_bytes, key_times
from leafwind.scene import Scene
from leafwind.scene.config import parse_scene_config


def run(quick: bool = False) -> list[dict]:
    sizes = [100, 1_000] if quick else [100, 1_000, 5_000]
    rows = []
    for n in sizes:
        sc = Scene(parse_scene_config({"duration": 2.0, "fps": 30.0,
                                       "layout": {"kind": "canopy", "count": n}}))
        times, _ = key_times(2.0, 30.0)
        _ = sc.rig  # build once: the rig is not what is measured
        sizes_mb = {}

        def export(tol=None, sc=sc, sizes_mb=sizes_mb):
            data = gltf_bytes(sc, texture_resolution=64, tolerance=tol)["scene.glb"]
            sizes_mb[tol] = len(data) / 1e6

        fns = {"poses": lambda sc=sc, t=times: sc.poses(t), "export": export,
               "export_tol": lambda export=export: export(1e-4)}
        best = interleaved_min(fns, repeats=1 if quick or n >= 5_000 else 3)
        leaf_keys = n * times.size
        for name in ("export", "export_tol"):
            rows.append({
                "bench": "export", "case": name, "leaves": n, "keys": int(times.size),
                "us_per_leaf_key": 1e6 * best[name] / leaf_keys,
                "x_poses": best[name] / best["poses"],
                "MB": sizes_mb[None if name == "export" else 1e-4],
                "peak_MB": None, "x_file": None,
            })
    rows.append(_memory_row(2_000, 10.0, 30.0))
    return rows


def _memory_row(n: int, duration: float, fps: float) -> dict:
    sc = Scene(parse_scene_config({"duration": duration, "fps": fps,
                                   "layout": {"kind": "canopy", "count": n}}))
    times, _ = key_times(duration, fps)
    _ = sc.rig
    out = {}

    def export(out=out):
        out["data"] = gltf_bytes(sc, texture_resolution=64)["scene.glb"]

    best = interleaved_min({"poses": lambda: sc.poses(times), "export": export}, repeats=1)
    size = len(out.pop("data"))
    tracemalloc.start()
    export()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    out.clear()
    return {"bench": "export", "case": "export_mem", "leaves": n, "keys": int(times.size),
            "us_per_leaf_key": 1e6 * best["export"] / (n * times.size),
            "x_poses": best["export"] / best["poses"], "MB": size / 1e6,
            "peak_MB": peak / 1e6, "x_file": peak / size}
