"""Leaf-tip trajectories as a PNG (matplotlib, imported only when a plot is asked for)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["trajectories_figure"]


def trajectories_figure(scene: Any, arrays: dict[str, np.ndarray], *, compare_helix: bool = False,
                        max_leaves: int = 6) -> bytes:
    """Tip paths in world (top and side views); with ``compare_helix``, like the paper's
    Fig. 2, the vertical motion of the lamina's edge with and without the coupling ``a``.
    """
    from matplotlib.figure import Figure

    from leafwind.motion import LeafSet, mat_apply
    from leafwind.plot import figure_png

    spec = scene.leaf_spec
    tip = np.array([0.0, 0.0, spec.petiole_length + spec.lamina_length])
    world = arrays["world"][:max_leaves]
    t = arrays["times"]
    pts = mat_apply(world, tip)
    fig = Figure(figsize=(12 if compare_helix else 8.5, 4.2))
    axes = fig.subplots(1, 3 if compare_helix else 2)
    for p in pts:
        axes[0].plot(p[:, 0], p[:, 2], lw=0.8)
        axes[1].plot(p[:, 0], p[:, 1], lw=0.8)
    axes[0].set(xlabel="x (m)", ylabel="z (m)", title="leaf tips, top view")
    axes[1].set(xlabel="x (m)", ylabel="y (m)", title="side view (+Y up)")
    if compare_helix:
        lv = scene.rig.leaves
        edge = np.array([0.5 * spec.lamina_width, 0.0,
                         spec.petiole_length + 0.5 * spec.lamina_length])
        with_a = mat_apply(arrays["local"][0], edge)[:, 1]
        no_a = LeafSet(wx=lv.wx, wy=lv.wy, wr=lv.wr, dx=lv.dx, dy=lv.dy, a=0.0,
                       drives=lv.drives).evaluate(t).local[0]
        axes[2].plot(t, mat_apply(no_a, edge)[:, 1], lw=0.8, label="a = 0")
        axes[2].plot(t, with_a, lw=0.8, label=f"a = {lv.a[0]:.2g}")
        axes[2].set(xlabel="t (s)", ylabel="edge height, leaf frame (m)",
                    title="helix coupling (Fig. 2)")
        axes[2].legend()
    fig.tight_layout()
    return figure_png(fig)
