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
    return rows + run_bake(quick) + run_cli_memory(quick)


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


def run_bake(quick: bool = False) -> list[dict]:
    """The exports against the pose update, per leaf-key (issue 19; same run, interleaved,
    best of 3): a 2,000-leaf canopy over 10 s at 30 fps (301 keys), ``Rig.world(times,
    out=buf)`` = 1. ``gltf`` is ``gltf_bytes(scene)`` as a user calls it (512 px texture),
    ``gltf_tex64`` the same with a 64 px texture (the fixed cost of painting it left out),
    ``gltf_cold`` the 512 px export with the scene's painted texture forgotten before each
    call (a first export: the texture is painted once per scene and resolution),
    ``gltf_bend`` the export with ``bend=True`` (the blades' morph weights), ``usd``
    ``save_usd`` to a ``.usdc`` (when OpenUSD is installed), ``poses`` ``Scene.poses`` for
    reference."""
    import tempfile
    from pathlib import Path

    import numpy as np

    from leafwind.export._bake import _TEXTURE_PNG

    cases = [(2_000, 10.0)] if quick else [(2_000, 10.0), (20_000, 1.0)]
    rows = []
    for n, duration in cases:
        sc = Scene(parse_scene_config({"duration": duration, "fps": 30.0,
                                       "layout": {"kind": "canopy", "count": n}}))
        rig = sc.rig
        times, _ = key_times(duration, 30.0)
        out = np.empty((n, times.size, 4, 4))
        with tempfile.TemporaryDirectory() as folder:
            fns = {"world": lambda rig=rig, t=times, out=out: rig.world(t, out=out),
                   "poses": lambda sc=sc, t=times: sc.poses(t),
                   "gltf": lambda sc=sc: gltf_bytes(sc),
                   "gltf_tex64": lambda sc=sc: gltf_bytes(sc, texture_resolution=64),
                   "gltf_cold": lambda sc=sc: (_TEXTURE_PNG.pop(sc, None), gltf_bytes(sc)),
                   "gltf_bend": lambda sc=sc: gltf_bytes(sc, bend=True)}
            try:
                import pxr.Usd  # noqa: F401

                from leafwind.export.usd import save_usd

                path = Path(folder) / "s.usdc"
                fns["usd"] = lambda sc=sc, path=path: save_usd(path, sc)
            except ImportError:
                pass
            best = interleaved_min(fns, repeats=1 if quick else 3)
        lk = n * times.size
        for name in fns:
            rows.append({"bench": "export", "case": f"bake_{name}", "leaves": n,
                         "keys": int(times.size), "us_per_leaf_key": 1e6 * best[name] / lk,
                         "x_world": best[name] / best["world"],
                         "x_poses": best[name] / best["poses"]})
    return rows


# VmHWM, not ru_maxrss: the latter keeps the high-water mark of the forked copy of this
# (large) process across exec.
_CHILD = r"""
import sys, time
from leafwind.cli import main
t0 = time.perf_counter()
if main(["export", *sys.argv[1:]]):
    raise SystemExit("leafwind export failed")
s = time.perf_counter() - t0
hwm = next(int(x.split()[1]) for x in open("/proc/self/status") if x.startswith("VmHWM"))
print("RESULT", hwm * 1024, s)
"""


def run_cli_memory(quick: bool = False) -> list[dict]:
    """Peak resident memory (``VmHWM``, Linux; the interpreter, numpy and numba included) of
    ``leafwind export -o s.glb`` in a fresh process: canopies of 2,000 leaves × 10 s and
    20,000 leaves × 1 s at 30 fps, as ``run_bake``; ``x_file`` is the peak over the file."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, duration in [(2_000, 10.0)] if quick else [(2_000, 10.0), (20_000, 1.0)]:
            scene = Path(tmp) / f"canopy{n}.toml"
            scene.write_text(f'duration = {duration}\nfps = 30\n[layout]\nkind = "canopy"\n'
                             f"count = {n}\n")
            out = Path(tmp) / f"s{n}.glb"
            done = subprocess.run([sys.executable, "-c", _CHILD, str(scene), "-o", str(out)],
                                  check=True, capture_output=True, text=True)
            line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT"))
            _, rss, secs = line.split()
            size = out.stat().st_size
            rows.append({"bench": "export", "case": "cli_glb_rss", "leaves": n,
                         "keys": round(duration * 30) + 1, "MB": size / 1e6,
                         "peak_MB": int(rss) / 1e6, "x_file": int(rss) / size,
                         "s": float(secs)})
    return rows
