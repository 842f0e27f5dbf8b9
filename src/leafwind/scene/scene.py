"""A scene: leaves on branches in a wind, a camera, a duration; poses on demand.

The renderer and the exporters read it in two parts: ``scene.rig.branches`` (twig →
branch → trunk, with their sway) and the leaves (``scene.rig.attachment``: each leaf's
frame on its twig; ``scene.rig.leaves``: the local motion of eqs. (9)-(13)). A glTF export
bakes ``Poses.branch`` into branch nodes and ``Poses.local`` into leaf nodes, children of
their twig with the attachment as rest transform.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from leafwind.errors import ConfigError, LeafwindError
from leafwind.motion import (
    AXES,
    Layout,
    LeafMotionParams,
    Poses,
    Rig,
    Wind,
    build_rig,
    canopy,
    single_leaf,
    twig,
)
from leafwind.scene.config import SceneConfig, config_error, load_scene_config

__all__ = ["Scene", "load_scene"]


class Scene:
    """A validated scene, ready to compute poses.

    Parameters
    ----------
    config : SceneConfig
    base_dir : Path, optional
        Folder that relative file names (outline, texture) are read from.
    """

    def __init__(self, config: SceneConfig | None = None, *, base_dir: Path | None = None):
        self.config = SceneConfig() if config is None else config
        self.base_dir = Path(".") if base_dir is None else Path(base_dir)

    @classmethod
    def default(cls) -> Scene:
        """The embedded default scene (one *Cornus walteri* leaf on a short twig)."""
        return cls(load_scene_config())

    def with_(self, **changes: Any) -> Scene:
        """A copy with top-level keys changed (e.g. ``seed``, ``duration``, ``fps``)."""
        try:
            cfg = SceneConfig.model_validate({**self.config.model_dump(), **changes})
        except ValidationError as exc:
            raise config_error(exc) from None
        return Scene(cfg, base_dir=self.base_dir)

    # ------------------------------------------------------------------ parts
    @cached_property
    def motion_params(self) -> LeafMotionParams:
        """The species' motion parameters with the file's overrides (before the wind)."""
        m = self.config.motion
        base = LeafMotionParams()
        changes: dict[str, Any] = {k: getattr(m, k) for k in ("wx", "wy", "wr", "dx", "dy", "a")
                                   if getattr(m, k) is not None}
        for ax in AXES:
            over = {k: v for k, v in getattr(m, ax).model_dump().items() if v is not None}
            if over:
                changes[ax] = replace(getattr(base, ax), **over)
        return self._located("motion", lambda: replace(base, **changes))

    @cached_property
    def wind(self) -> Wind:
        w = self.config.wind
        over = {k: getattr(w, k) for k in ("speed", "gustiness", "turbulence")
                if getattr(w, k) is not None}
        return self._located("wind", lambda: Wind.preset(
            w.preset, direction=tuple(w.direction), sync=w.sync, seed=self.config.seed, **over))

    @cached_property
    def layout(self) -> Layout:
        c = self.config.layout
        seed = self.config.seed
        if c.kind == "single":
            return single_leaf(twig_length=c.twig_length, twig_thickness=c.twig_thickness)
        if c.kind == "twig":
            return twig(pairs=c.pairs, length=c.twig_length, thickness=c.twig_thickness,
                        variation=c.variation, rng=seed)
        return canopy(c.count, rng=seed, height=c.height, pairs=c.pairs, variation=c.variation)

    @cached_property
    def rig(self) -> Rig:
        """Branches + leaves in the wind (see :class:`leafwind.motion.Rig`)."""
        return build_rig(self.layout, self.motion_params, self.wind, rng=self.config.seed,
                         variation=self.config.layout.variation)

    @cached_property
    def leaf_spec(self) -> Any:
        """The leaf's shape (:class:`leafwind.geometry.LeafSpec`), from the species or files."""
        from leafwind.geometry import default_leaf, load_outline

        c = self.config.leaf
        spec = default_leaf()
        if c.outline:
            spec = spec.with_outline(load_outline(self.base_dir / c.outline))
        dims = {k: getattr(c, k) for k in ("petiole_length", "petiole_base_radius",
                                           "petiole_top_radius") if getattr(c, k) is not None}
        return replace(spec, **dims) if dims else spec

    @property
    def leaf_scale(self) -> NDArray[np.float64]:
        """Size of each leaf, (L,): the layout's per-leaf variation times ``leaf.scale``.

        The renderer draws leaf i with ``world[i] · diag(s, s, s, 1)``.
        """
        return self.layout.leaf_scale * self.config.leaf.scale

    @property
    def n_leaves(self) -> int:
        return self.layout.n_leaves

    def times(self) -> NDArray[np.float64]:
        """Frame times ``arange(round(duration · fps)) / fps``, shape (T,)."""
        n = max(1, round(self.config.duration * self.config.fps))
        return np.arange(n) / self.config.fps

    def poses(self, times: NDArray | None = None) -> Poses:
        """Every transform at ``times`` (default: every frame), see :class:`Poses`."""
        return self.rig.poses(self.times() if times is None else times)

    def parameters(self) -> dict[str, NDArray]:
        """The parameters used, as arrays (for the poses file)."""
        lv = self.rig.leaves
        out: dict[str, NDArray] = {
            "WX": lv.wx, "WY": lv.wy, "WR": lv.wr, "DX": lv.dx, "DY": lv.dy, "a": lv.a,
            "branch_index": self.rig.branch_index, "attachment": self.rig.attachment,
            "branch_parent": self.rig.branches.parent,
            "leaf_scale": self.leaf_scale,
            "seed": np.array(self.config.seed), "fps": np.array(self.config.fps),
            "scene": np.array(self.config.model_dump_json()),
        }
        for k, ax in enumerate(AXES):
            ch = self.rig.leaves.drives[k].bank[0]
            out[f"beta_{ax}"] = np.array(ch.beta)
            out[f"period_{ax}"] = np.array(ch.period)
            out[f"phase_{ax}"] = np.array(ch.phase)
        return out

    @staticmethod
    def _located(section: str, fn: Any) -> Any:
        try:
            return fn()
        except ConfigError:
            raise
        except LeafwindError as exc:
            raise ConfigError(f"{section}.{exc}") from None


def load_scene(path: str | Path | None = None) -> Scene:
    """Read, validate and build a scene file; None: the embedded default."""
    cfg = load_scene_config(path)
    return Scene(cfg, base_dir=Path(path).parent if path is not None else None)
