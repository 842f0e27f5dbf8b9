"""Every scene file in examples/ loads, passes its checks and renders a frame that moves.

Rendered small (160x90, no MSAA) so that none rots and the suite stays quick.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.toml"))


def test_the_examples_are_there():
    names = {p.stem for p in EXAMPLES}
    # The list: a single leaf, a twig, the branch, the tree, a grove in a moderate
    # breeze and in a gale.
    assert {"single-leaf", "twig", "branch", "tree", "grove-breeze", "grove-gale"} <= names, names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_an_example_renders_and_moves(path, gl):
    from leafwind.render import Renderer
    from leafwind.scene import load_scene

    sc = load_scene(path)
    sc.check()
    r = Renderer(sc, size=(160, 90), samples=0, shadow_size=512, ctx=gl)
    try:
        t = 0.5 * sc.config.duration
        a = r.render(t).astype(np.int16)
        b = r.render(t + 0.5).astype(np.int16)
    finally:
        r.release()
    assert a.shape == (90, 160, 3)
    # A picture, not a flat fill: the subject, the ground and the sky differ.
    assert a.std() > 8, f"{path.name}: a flat frame (std {a.std():.1f})"
    # The wind moves the subject: half a second later some pixels have changed.
    moved = np.abs(a - b).max(axis=-1) > 24
    assert moved.mean() > 1e-3, f"{path.name}: nothing moved in 0.5 s"
