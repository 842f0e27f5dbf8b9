"""Export a small canopy (trunk → limbs → twigs, 16 leaves) and what Blender should see.

    .venv/bin/python tools/blender_expect.py out/blender.glb [--frames 0,13,37]

The JSON (``out/blender.json``) holds the node hierarchy (each leaf node's parent branch),
the key count and fps of the clip, and the world matrices leafwind itself computes
(``Scene.poses``, glTF axes: +Y up) of some nodes at some frames, for
``tools/blender_check.py`` to compare with what Blender evaluates after importing the glb.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from leafwind._io import write_bytes_atomic
from leafwind.export.gltf import key_times, save_gltf
from leafwind.scene import Scene
from leafwind.scene.config import parse_scene_config

SCENE = {"seed": 3, "duration": 2.0, "fps": 24.0,
         "layout": {"kind": "canopy", "count": 16}}


def write_expected(glb: Path, frames: tuple[int, ...] = (0, 13, 37)) -> Path:
    """Write ``glb`` and its expectations (``glb`` with suffix .json); return the JSON path."""
    sc = Scene(parse_scene_config(SCENE))
    save_gltf(glb, sc, texture_resolution=64)
    times, _ = key_times(sc.config.duration, sc.config.fps)
    frames = tuple(f for f in frames if f < times.size)
    poses = sc.poses(times[list(frames)])
    rig = sc.rig
    s = sc.leaf_scale
    matrices: dict[str, list] = {}
    for i in range(len(rig.leaves)):
        scale = np.diag([s[i], s[i], s[i], 1.0])
        matrices[f"leaf_{i}"] = poses.base[i].tolist()
        matrices[f"leaf_{i}_lamina"] = (poses.world[i] @ scale).tolist()
    for b in range(len(rig.branches)):
        matrices[f"branch_{b}"] = poses.branch[b].tolist()
    doc = {
        "glb": glb.name, "fps": sc.config.fps, "keys": int(times.size),
        "frames": list(frames),
        "branches": [f"branch_{b}" for b in range(len(rig.branches))],
        "branch_parent": {f"branch_{b}": (None if p < 0 else f"branch_{p}")
                          for b, p in enumerate(rig.branches.parent)},
        "leaf_parent": {f"leaf_{i}": f"branch_{b}" for i, b in enumerate(rig.branch_index)},
        "matrices_gltf": matrices,
    }
    out = glb.with_suffix(".json")
    write_bytes_atomic(out, json.dumps(doc, indent=1).encode())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("glb", type=Path)
    ap.add_argument("--frames", default="0,13,37")
    args = ap.parse_args()
    path = write_expected(args.glb, tuple(int(f) for f in args.frames.split(",")))
    print(f"wrote {args.glb} and {path}")


if __name__ == "__main__":
    main()
