"""glTF export: µs per leaf-key, and as a ratio to computing the same poses.

For procedural canopies of n leaves, 2 s of keys at 30 fps (61 keys): the time to build the
whole ``.glb`` in memory (baking, quaternions, packing, JSON; the leaf texture at 64 px so
that it does not dominate small scenes), with and without key reduction, against
``Scene.poses`` at the same times (the floor: the export computes those transforms and more).
"""

from __future__ import annotations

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
            })
    return rows
