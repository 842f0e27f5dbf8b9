"""Renderer.silhouette: the leaves' coverage, unlit, against the lit frame's leaf pixels."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.render import Renderer
from leafwind.scene import Scene


def _coverage(r: Renderer, t: float, parts: set[str]) -> np.ndarray:
    """Pixels where the lit frame with only ``parts`` drawn differs from sky and ground."""
    saved = r._vaos
    try:
        r._vaos = []
        bare = r.render(t).astype(int)
        r._vaos = [v for v in saved if v[0] in parts]
        lit = r.render(t).astype(int)
    finally:
        r._vaos = saved
    return np.abs(lit - bare).sum(-1) > 6


@pytest.mark.parametrize("motion", ["gpu", pytest.param("cpu", marks=pytest.mark.slow)])
def test_silhouette_is_where_the_leaves_are_drawn(gl, motion):
    """The default scene (a twig: bark, petioles, bent laminae): white where the lit
    frame shows a leaf, black on the sky, the ground and bark in front of nothing."""
    sc = Scene.default()
    # No MSAA in the lit reference either: a sub-pixel petiole then covers the same pixels.
    r = Renderer(sc, size=(192, 128), motion=motion, ctx=gl, samples=0, shadow_size=256,
                 shadows=False)
    try:
        mask = r.silhouette(2.0)
        assert mask.shape == (128, 192) and mask.dtype == bool
        leaves = _coverage(r, 2.0, {"lamina", "petiole"})
        bark = _coverage(r, 2.0, {"bark"}) & ~leaves
        assert 0.005 < mask.mean() < 0.5, mask.mean()
        iou = (mask & leaves).sum() / (mask | leaves).sum()
        assert iou > 0.95, iou  # the rest: leaves behind bark, hidden in the mask
        assert bark.sum() > 20 and not (mask & bark).any()
        # The mask moves with the wind: another time covers other pixels.
        assert (r.silhouette(6.5) != mask).sum() > 10
        # and the next normal frame is lit again (the silhouette switch is undone)
        frame = r.render(2.0)
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    finally:
        r.release()
