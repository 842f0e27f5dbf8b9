"""Render the pictures of docs/trees.md: each tree preset and a grove, 400x300, t = 2 s.

    python tools/tree_figures.py [OUT_DIR]      # default docs/trees

Each scene is the preset in a gentle breeze, framed automatically (from a little below,
the horizon in the lower third), with the renderer's default look.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image

from leafwind.render import Renderer
from leafwind.scene import Scene, SceneConfig

SCENES = {
    "cornus-walteri": {"layout": {"kind": "tree", "preset": "cornus-walteri"}},
    "branch": {"seed": 1, "layout": {"kind": "tree", "preset": "branch"}},
    "columnar": {"layout": {"kind": "tree", "preset": "columnar"}},
    "spreading": {"layout": {"kind": "tree", "preset": "spreading"}},
    "grove": {"layout": {"kind": "grove", "preset": "cornus-walteri", "trees": 5,
                         "count": 1500}},
}


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, cfg in SCENES.items():
        scene = Scene(SceneConfig.model_validate({**cfg, "wind": {"preset": "gentle-breeze"}}))
        r = Renderer(scene, size=(400, 300), samples=4)
        try:
            Image.fromarray(r.render(2.0)).save(out / f"{name}.png", optimize=True)
        finally:
            r.release()
        print(f"wrote {out / f'{name}.png'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/trees"))
