"""USD export against the glTF export and against computing the same poses.

For procedural canopies of 2,000 and 20,000 leaves over 1 s at 30 fps (31 keys), and of
2,000 leaves over 10 s (301 keys: glTF's fixed cost per channel spread over more keys), each
written to a file (``.usdc``, and ``.glb`` for comparison, the leaf texture at 64 px):

``x_world``
    The export's time as a ratio to ``Rig.world(times, out=buf)`` at the same keys (the
    compiled pose update; issue 19's target: ≤ 8× for USD), interleaved in the same run.
    ``usd_xforms`` is the USD export with ``branches="xforms"`` (one animated Xform per
    branch, the layout for editing single branches) for comparison.
``bytes_per_leaf_key``
    The file's size over leaves × keys (USD carries lamina and petiole instances, each
    with position, orientation, scale, velocity and angular velocity per key).
``us_per_leaf_key`` / ``x_poses``
    The export's best time over leaves × keys, and as a ratio to ``Scene.poses`` at the
    same times (the floor: the export computes those transforms and more).
``peak_MB`` / ``x_file``
    The rise of the process's peak resident memory during one export (``VmHWM``, which
    counts USD's C++ allocations too; measured in a fresh process per export), and that
    as a ratio to the file's size.
"""

from __future__ import annotations

import multiprocessing as mp
import tempfile
from pathlib import Path

from bench._timing import interleaved_min

FPS = 30.0
CASES = [(2_000, 1.0), (20_000, 1.0), (2_000, 10.0)]   # leaves, seconds


def _scene(n: int, duration: float):
    from leafwind.scene import Scene
    from leafwind.scene.config import parse_scene_config

    sc = Scene(parse_scene_config({"duration": duration, "fps": FPS,
                                   "layout": {"kind": "canopy", "count": n}}))
    _ = sc.rig  # built once: the rig is not what is measured
    return sc


def _save(fmt: str, sc, path: Path) -> None:
    if fmt in ("usd", "usd_xforms"):
        from leafwind.export.usd import save_usd

        save_usd(path, sc, texture_resolution=64,
                 branches="xforms" if fmt == "usd_xforms" else "instanced")
    else:
        from leafwind.export.gltf import save_gltf

        save_gltf(path, sc, texture_resolution=64)


def _hwm_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return 0


def _rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def _peak_child(fmt: str, n: int, duration: float, folder: str, out) -> None:
    import pxr.Usd  # noqa: F401  (imported before the baseline, as in a real session)

    sc = _scene(n, duration)
    before = _rss_kb()
    path = Path(folder) / f"peak.{'usdc' if fmt == 'usd' else 'glb'}"
    _save(fmt, sc, path)
    out.put((_hwm_kb() - before) * 1024)


def _peak(fmt: str, n: int, duration: float, folder: str) -> float:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_peak_child, args=(fmt, n, duration, folder, q))
    p.start()
    value = q.get(timeout=600)
    p.join(timeout=60)
    return float(value)


def run(quick: bool = False) -> list[dict]:
    import numpy as np

    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for n, duration in CASES[:1] if quick else CASES:
            sc = _scene(n, duration)
            times = np.arange(round(duration * FPS) + 1) / FPS
            paths = {"usd": Path(folder) / "s.usdc", "usd_xforms": Path(folder) / "x.usdc",
                     "gltf": Path(folder) / "s.glb"}
            buf = np.empty((n, times.size, 4, 4))
            fns = {"world": lambda sc=sc, t=times, buf=buf: sc.rig.world(t, out=buf),
                   "poses": lambda sc=sc, t=times: sc.poses(t),
                   "usd": lambda sc=sc, p=paths: _save("usd", sc, p["usd"]),
                   "usd_xforms": lambda sc=sc, p=paths: _save("usd_xforms", sc, p["usd_xforms"]),
                   "gltf": lambda sc=sc, p=paths: _save("gltf", sc, p["gltf"])}
            best = interleaved_min(fns, repeats=2 if quick or n * times.size > 100_000 else 3)
            del buf
            leaf_keys = n * times.size
            for fmt in ("usd", "usd_xforms", "gltf"):
                size = paths[fmt].stat().st_size
                peak = None if fmt == "usd_xforms" else _peak(fmt, n, duration, folder)
                rows.append({
                    "bench": "usd", "case": fmt, "leaves": n, "keys": int(times.size),
                    "bytes_per_leaf_key": size / leaf_keys,
                    "us_per_leaf_key": 1e6 * best[fmt] / leaf_keys,
                    "ns_world": 1e9 * best["world"] / leaf_keys,
                    "x_world": best[fmt] / best["world"],
                    "x_poses": best[fmt] / best["poses"],
                    "MB": size / 1e6, "peak_MB": None if peak is None else peak / 1e6,
                    "x_file": None if peak is None else peak / size,
                })
    return rows
