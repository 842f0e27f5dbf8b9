"""Import a leafwind .glb into Blender and check it against leafwind's own poses.

    blender -b --factory-startup --python-exit-code 1 --python tools/blender_check.py \
        -- FILE.glb [FILE.json]

FILE.json (default: beside the glb) comes from ``tools/blender_expect.py``. Checks, in
Blender's own glTF importer (bpy.ops.import_scene.gltf):

- the hierarchy: every leaf node ``leaf_i`` is an object parented to its branch object,
  with ``leaf_i_lamina`` and ``leaf_i_petiole`` below it; branches parented as in leafwind;
- the animation: every animated object has an action whose f-curves hold one keyframe per
  key, over frames 0 … keys − 1 (the scene's fps is set to the clip's before import, so
  key k lands on frame k);
- the motion: world matrices Blender evaluates at some frames equal leafwind's (converted
  from glTF's +Y up to Blender's +Z up, ``C · M · Cᵀ``) within 1e-4.

Prints one line per check and a last line ``VERDICT: PASS`` or ``VERDICT: FAIL``; exits 1
on failure (with ``--python-exit-code 1``).
"""

import json
import sys
import warnings
from pathlib import Path

import bpy
import numpy as np

# Debian's Blender 3.4 importer still says np.bool, which numpy 1.24 removed.
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    if not hasattr(np, "bool"):
        np.bool = bool

TOL = 1e-4
# glTF (+Y up) → Blender (+Z up): (x, y, z) → (x, -z, y).
C = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


def main(argv: list[str]) -> bool:
    glb = Path(argv[0])
    expect = json.loads((Path(argv[1]) if len(argv) > 1 else glb.with_suffix(".json"))
                        .read_text())
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = round(expect["fps"])
    scene.render.fps_base = scene.render.fps / expect["fps"]
    bpy.ops.import_scene.gltf(filepath=str(glb))
    objs = bpy.data.objects
    ok = True

    def check(cond: bool, what: str) -> None:
        nonlocal ok
        ok &= bool(cond)
        print(f"{'ok  ' if cond else 'FAIL'} {what}")

    # Hierarchy.
    missing = [n for n in [*expect["branches"], *expect["leaf_parent"]] if n not in objs]
    check(not missing, f"{len(expect['branches'])} branch and {len(expect['leaf_parent'])} "
          f"leaf nodes imported" + (f" (missing {missing[:5]})" if missing else ""))
    bad = [b for b, p in expect["branch_parent"].items()
           if b in objs and (objs[b].parent.name if objs[b].parent else None) != p]
    bad += [leaf for leaf, p in expect["leaf_parent"].items()
            if leaf in objs and (objs[leaf].parent is None or objs[leaf].parent.name != p)]
    bad += [f"{leaf}_{part}" for leaf in expect["leaf_parent"] for part in ("lamina", "petiole")
            if f"{leaf}_{part}" not in objs or objs[f"{leaf}_{part}"].parent != objs.get(leaf)]
    check(not bad, "branch → leaf → lamina/petiole parents as in leafwind"
          + (f" (wrong: {bad[:5]})" if bad else ""))

    # Animation: actions, keyframes, frame range.
    keys = expect["keys"]
    animated = [o for o in objs if o.animation_data and o.animation_data.action]
    counts = {len(fc.keyframe_points) for o in animated for fc in o.animation_data.action.fcurves}
    ranges = {tuple(round(v, 4) for v in o.animation_data.action.frame_range) for o in animated}
    laminae = [f"{leaf}_lamina" for leaf in expect["leaf_parent"]]
    check(all(n in {o.name for o in animated} for n in laminae),
          f"{len(animated)} animated objects, every lamina among them")
    check(counts == {keys}, f"keyframes per f-curve: {sorted(counts)} (expected {keys})")
    check(ranges == {(0.0, float(keys - 1))},
          f"action frame range {sorted(ranges)} (expected (0, {keys - 1}))")

    # Motion: world matrices at frames.
    worst = 0.0
    for f_i, frame in enumerate(expect["frames"]):
        scene.frame_set(frame)
        bpy.context.view_layer.update()
        for name, mats in expect["matrices_gltf"].items():
            want = C @ np.asarray(mats[f_i]) @ C.T
            got = np.array(objs[name].matrix_world)
            worst = max(worst, float(np.abs(got - want).max()))
    n = len(expect["matrices_gltf"])
    check(worst < TOL, f"world matrices of {n} nodes at frames {expect['frames']}: "
          f"max |Blender − leafwind| = {worst:.2e} (tolerance {TOL:g})")
    print(f"VERDICT: {'PASS' if ok else 'FAIL'} (Blender {bpy.app.version_string})")
    return ok


argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if not argv:
    print("usage: blender -b --factory-startup --python tools/blender_check.py -- FILE.glb")
    sys.exit(2)
sys.exit(0 if main(argv) else 1)
