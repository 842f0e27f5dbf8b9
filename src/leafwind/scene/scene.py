"""A scene: leaves on branches in a wind, a camera, a duration; poses on demand.

The renderer and the exporters read it in two parts: ``scene.rig.branches`` (twig →
branch → trunk, with their sway) and the leaves (``scene.rig.attachment``: each leaf's
frame on its twig; ``scene.rig.leaves``: the local motion of eqs. (9)-(13)). A glTF export
bakes ``Poses.branch`` into branch nodes and ``Poses.local`` into leaf nodes, children of
their twig with the attachment as rest transform.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import ValidationError

from leafwind.errors import ConfigError, LeafwindError
from leafwind.motion import (
    AXES,
    FlutterParams,
    Layout,
    LeafMotionParams,
    Poses,
    Rig,
    Wind,
    build_rig,
    canopy,
    grove,
    single_leaf,
    tree,
    twig,
)
from leafwind.scene.config import SceneConfig, config_error, load_scene_config, scene_error

__all__ = ["Scene", "load_scene"]


class Scene:
    """A validated scene, ready to compute poses.

    Parameters
    ----------
    config : SceneConfig
    base_dir : Path, optional
        Folder that relative file names (outline, texture) are read from.
    source : str or PathLike, optional
        The scene file, named at the start of every error found later (an outline file
        that cannot be read: ``scene.toml: leaf.outline: cannot read ...``).
    """

    def __init__(self, config: SceneConfig | None = None, *, base_dir: Path | None = None,
                 source: str | os.PathLike[str] | None = None):
        self.config = SceneConfig() if config is None else config
        self.base_dir = Path(".") if base_dir is None else Path(base_dir)
        self.source = None if source is None else os.fspath(source)

    @classmethod
    def default(cls) -> Scene:
        """The embedded default scene: a cut *Cornus walteri* branch (48 leaves) in a moderate
        breeze, flutter on. ``Scene(SceneConfig())`` is one leaf on a short twig (every key
        at its default, the paper's setting)."""
        return cls(load_scene_config())

    def with_(self, **changes: Any) -> Scene:
        """A copy with top-level keys changed (e.g. ``seed``, ``duration``, ``fps``).

        Keys the file left unset stay unset: a canopy without a ``[camera]`` is still
        framed automatically. Changing ``layout`` drops the single leaf's default camera
        (``changes`` may set one).
        """
        from leafwind.scene.config import SINGLE_LEAF_CAMERA

        data = self.config.model_dump(exclude_unset=True)
        if "layout" in changes and self.config.camera == SINGLE_LEAF_CAMERA:
            data.pop("camera", None)
        try:
            cfg = SceneConfig.model_validate({**data, **changes})
        except ValidationError as exc:
            raise config_error(exc) from None
        return Scene(cfg, base_dir=self.base_dir, source=self.source)

    def error(self, key: str, message: str | None = None, **fields: Any) -> ConfigError:
        """A :class:`ConfigError` about ``key``, in the one form of scene errors
        (:func:`leafwind.scene.config.scene_error`): ``FILE: key.path: message``, or
        from the fields ``value`` and ``allowed``, ``FILE: key.path must be ...``."""
        return scene_error(key, message, self.source, **fields)

    @contextmanager
    def keys(self, section: str, names: dict[str, str] | None = None) -> Iterator[None]:
        """Turn a lower layer's :class:`LeafwindError` into this scene's error about the
        key it came from: its ``param`` (an API name) becomes ``names[param]``, else
        ``section.param`` (``speed`` → ``wind.speed``), its fields kept; an error without
        a ``param`` is about ``section``. A ConfigError (already a key path) gets this
        scene's file if it names none."""
        try:
            yield
        except ConfigError as exc:
            if exc.source or self.source is None:
                raise
            fields = {"allowed": exc.allowed, **({"value": exc.value} if exc.has_value else {})}
            raise ConfigError(exc.message, param=exc.param, source=self.source, more=exc.more,
                              **({} if exc.message is not None else fields)) from None
        except LeafwindError as exc:
            if exc.param is None:
                raise self.error(section, str(exc)) from None
            key = (names or {}).get(exc.param, f"{section}.{exc.param}")
            if exc.message is not None:
                raise self.error(key, exc.message) from None
            fields: dict[str, Any] = {"allowed": exc.allowed}
            if exc.has_value:
                fields["value"] = exc.value
            raise self.error(key, **fields) from None

    def check(self) -> None:
        """Build what ``render``, ``export`` and ``poses`` build from the file, so that
        every error they would raise about it is raised now: :meth:`checks`, in order.

        ``leafwind scene check`` and ``leafwind poses`` call it (``render`` and ``export``
        add their own settings' checks, which ``scene check`` runs too).
        """
        for _, run in self.checks():
            run()

    def checks(self) -> list[tuple[str, Callable[[], None]]]:
        """The scene's own checks as ``(what, run)`` pairs: the rig (layout, wind,
        motion), the leaf's shape (``leaf.outline`` / ``leaf.photo``, read and
        triangulated as the renderer does), a given texture file. Every value and the
        camera were checked when the file was read. A check raises :class:`ConfigError`
        naming the key."""
        return [("rig", self._check_rig), ("leaf shape", self._check_leaf),
                ("leaf texture", self._check_texture)]

    def _check_rig(self) -> None:
        _ = self.rig

    def _check_leaf(self) -> None:
        from leafwind.geometry import lamina_mesh

        spec = self.leaf_spec
        if self.config.leaf.outline or self.config.leaf.photo:
            key = "leaf.outline" if self.config.leaf.outline else "leaf.photo"
            try:  # the renderer's two meshes: full detail and the 4-triangle card
                lamina_mesh(spec.outline, petiole_length=spec.petiole_length)
                lamina_mesh(spec.outline, petiole_length=spec.petiole_length, max_triangles=4)
            except LeafwindError as exc:
                raise self.error(key, f"cannot build the lamina: {exc}") from None

    def _check_texture(self) -> None:
        if self.config.leaf.texture:
            self._texture_file()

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
                with self.keys(f"motion.{ax}"):
                    changes[ax] = replace(getattr(base, ax), **over)
        with self.keys("motion"):
            return replace(base, **changes)

    @cached_property
    def wind(self) -> Wind:
        w = self.config.wind
        over = {k: getattr(w, k) for k in ("speed", "gustiness", "turbulence", "gust_length")
                if getattr(w, k) is not None}
        with self.keys("wind", {"seed": "seed"}):
            return Wind.preset(w.preset, direction=tuple(w.direction), sync=w.sync,
                               seed=self.config.seed, **over)

    @cached_property
    def layout(self) -> Layout:
        c = self.config.layout
        seed = self.config.seed
        names = {"rng": "seed", "length": "layout.twig_length",
                 "thickness": "layout.twig_thickness", "n_leaves": "layout.count"}
        with self.keys("layout", names):
            if c.kind == "single":
                return single_leaf(twig_length=c.twig_length, twig_thickness=c.twig_thickness)
            if c.kind == "twig":
                return twig(pairs=c.pairs, length=c.twig_length, thickness=c.twig_thickness,
                            variation=c.variation, rng=seed)
            if c.kind == "canopy":
                return canopy(1 if c.count is None else c.count, rng=seed, height=c.height,
                              pairs=c.pairs,
                              variation=c.variation, branches=c.branches)
            count = c.count
            preset = self.tree_preset
            if c.kind == "tree":
                return tree(count, preset=preset, rng=seed, variation=c.variation)
            return grove(c.trees, positions=c.positions, preset=preset, n_leaves=count,
                         rng=seed, variation=c.variation)

    @property
    def tree_preset(self) -> str | Path:
        """``layout.preset``: a built-in's name, or a preset file's path (relative to the
        scene file's folder)."""
        name = self.config.layout.preset
        return self.base_dir / name if name.lower().endswith(".toml") else name

    @cached_property
    def rig(self) -> Rig:
        """Branches + leaves in the wind (see :class:`leafwind.motion.Rig`).

        With ``loop = true`` every noise period (leaves, gust, branch sway, sync) is moved to
        the nearest ``duration / m``, m ≥ 1 (:func:`leafwind.motion.wind.loop_period`), so
        ``poses(t + duration)`` equals ``poses(t)`` and the clip loops.
        """
        c = self.config
        layout, motion, wind = self.layout, self.motion_params, self.wind
        with self.keys("motion", {"rng": "seed", "loop": "duration",
                                  "variation": "layout.variation"}):
            rig = build_rig(layout, motion, wind, rng=c.seed, variation=c.layout.variation,
                            loop=c.duration if c.loop else None)
        self._warn_anchored(rig)
        return self._with_flutter(rig)

    @cached_property
    def flutter_params(self) -> FlutterParams:
        """``[motion] flutter, bend`` and their amplitudes (unset: the species')."""
        m = self.config.motion
        names = {"pitch": "motion.flutter_pitch", "twist": "motion.flutter_twist"}
        over = {k: v for k, v in (("pitch", m.flutter_pitch), ("twist", m.flutter_twist),
                                  ("bend_angle", m.bend_angle), ("curl_angle", m.curl_angle))
                if v is not None}
        with self.keys("motion", names):
            return FlutterParams(flutter=m.flutter, bend=m.bend, **over)

    def _with_flutter(self, rig: Rig) -> Rig:
        from leafwind.motion.flutter import build_flutter

        c = self.config
        with self.keys("motion", {"rng": "seed", "loop": "duration"}):
            fs = build_flutter(rig.leaves.n, self.flutter_params, speed=self.wind.speed,
                               pivot=self.leaf_spec.petiole_length * self.leaf_scale,
                               rng=c.seed, variation=c.layout.variation,
                               loop=c.duration if c.loop else None)
        if fs is None:
            return rig
        return Rig(rig.branches, rig.leaves, rig.branch_index, rig.attachment, fs)

    def _warn_anchored(self, rig: Rig) -> None:
        # An anchored channel is the paper's path only over [0, period]; past it the clip
        # plays the path backwards (continuous, but not what such a study wants to see).
        import warnings

        from leafwind.errors import MotionWarning

        duration = self.config.duration
        for ax, d in zip(AXES, rig.leaves.drives, strict=True):
            ch = d.bank[0]
            if ch.anchored and not 0.0 <= ch.phase <= ch.period - duration:
                warnings.warn(MotionWarning(
                    f"motion.{ax}: an anchored channel's path lasts period = {ch.period:g} s "
                    f"(after the wind), but phase + duration = {ch.phase + duration:g} s; "
                    f"past its end the clip plays the path backwards (raise "
                    f"motion.{ax}.period or lower the phase or duration)"), stacklevel=2)

    @cached_property
    def leaf_photo(self) -> Any:
        """What ``leaf.photo`` gives (:class:`leafwind.geometry.image.ImageOutline`: outline,
        aligned texture, petiole length found), or None without a photo."""
        c = self.config.leaf
        if not c.photo:
            return None
        from leafwind._inputs import check_input_file
        from leafwind.geometry.image import outline_from_image

        path = self.base_dir / c.photo
        with self.keys("leaf.photo"):
            check_input_file(path, "image", param="leaf.photo", error=ConfigError)
        try:
            return outline_from_image(path)
        except LeafwindError as exc:
            raise self.error("leaf.photo", f"cannot read {str(path)!r}: {exc}") from None

    @cached_property
    def leaf_spec(self) -> Any:
        """The leaf's shape (:class:`leafwind.geometry.LeafSpec`), from the species or files.

        ``leaf.outline`` (an outline file) or ``leaf.photo`` (a photo or scan, through
        :func:`leafwind.geometry.image.outline_from_image`) replace the species' lamina; a
        stalk found in the photo sets the petiole length unless ``leaf.petiole_length`` does.
        """
        from leafwind.geometry import default_leaf, load_outline

        c = self.config.leaf
        if c.outline and c.photo:
            raise self.error("leaf.photo", "give leaf.outline or leaf.photo, not both "
                             f"(got {c.outline!r} and {c.photo!r})")
        spec = default_leaf()
        dims = {k: getattr(c, k) for k in ("petiole_length", "petiole_base_radius",
                                           "petiole_top_radius") if getattr(c, k) is not None}
        if c.outline:
            from leafwind._inputs import check_input_file

            path = self.base_dir / c.outline
            with self.keys("leaf.outline"):  # suffix, kind of file, size: before a byte is read
                check_input_file(path, "outline", param="leaf.outline", error=ConfigError)
            try:
                spec = spec.with_outline(load_outline(path))
            except LeafwindError as exc:
                raise self.error("leaf.outline", f"cannot read {str(path)!r}: {exc}") from None
        elif c.photo:
            photo = self.leaf_photo
            spec = spec.with_outline(photo.outline)
            if photo.petiole_length is not None and "petiole_length" not in dims:
                dims["petiole_length"] = float(photo.petiole_length)
        return replace(spec, **dims) if dims else spec

    @property
    def texture_frame(self) -> Any:
        """The rectangle of the lamina plane the leaf texture covers: the outline's bounding
        box (:class:`leafwind.geometry.TextureFrame`), the frame of ``lamina_mesh``'s uvs."""
        from leafwind.geometry import TextureFrame

        return TextureFrame.around(self.leaf_spec.outline)

    def leaf_texture(self, side: str = "upper", *,
                     resolution: int = 512) -> NDArray[np.uint8] | None:
        """The lamina's texture, RGBA uint8 ``(H, W, 4)`` in :attr:`texture_frame`.

        Sources, first that applies: ``leaf.texture`` (an image file, read as it is: it
        must already cover the outline's bounding box, upper side, tip up, as
        :mod:`leafwind.geometry.uv` says), ``leaf.photo`` (the photo resampled into the
        frame, alpha = coverage of the outline, ``resolution`` pixels on the longer side),
        else the procedural *Cornus walteri* texture
        (:func:`leafwind.geometry.texture.leaf_texture`, the scene's seed).

        ``side="lower"``: the procedural underside; None when a file or photo gives the
        texture (they show the upper side only; draw it paler for back faces).
        """
        from leafwind._validate import check_choice, check_int

        side = check_choice("side", side, ("upper", "lower"), error=ConfigError)
        resolution = check_int("resolution", resolution, lo=16, hi=8192, error=ConfigError)
        c = self.config.leaf
        if c.texture:
            return None if side == "lower" else self._texture_file()
        if c.photo:
            return None if side == "lower" else self._photo_texture(resolution)
        from leafwind.geometry.texture import leaf_texture

        return leaf_texture(self.leaf_spec.outline, side=side, resolution=resolution,
                            frame=self.texture_frame, rng=self.config.seed)

    def _texture_file(self) -> NDArray[np.uint8]:
        from leafwind.geometry.texture import read_texture

        path = self.base_dir / self.config.leaf.texture
        with self.keys("leaf.texture", {"image": "leaf.texture"}):
            return read_texture(path, param="leaf.texture", error=ConfigError)

    def _photo_texture(self, resolution: int) -> NDArray[np.uint8]:
        from scipy import ndimage

        from leafwind.geometry.texture import texture_alpha

        photo = self.leaf_photo
        frame = self.texture_frame
        h, w = frame.shape_for(resolution)
        src = photo.texture
        cc, rr = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        pts = frame.from_pixels(np.stack([cc, rr], axis=-1), w, h)
        xy = photo.frame.to_pixels(pts, src.shape[1], src.shape[0])
        coords = [xy[..., 1] - 0.5, xy[..., 0] - 0.5]
        tex = np.empty((h, w, 4), dtype=np.uint8)
        for ch in range(3):
            val = ndimage.map_coordinates(src[..., ch].astype(np.float64), coords, order=1,
                                          mode="nearest")
            tex[..., ch] = np.clip(np.rint(val), 0, 255).astype(np.uint8)
        alpha = texture_alpha(self.leaf_spec.outline, (h, w), frame)
        tex[..., 3] = np.clip(np.rint(alpha * 255.0), 0, 255).astype(np.uint8)
        return tex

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

    def poses(self, times: NDArray | None = None, *, jit: bool | None = None) -> Poses:
        """Every transform at ``times`` (default: every frame), see :class:`Poses`:
        :meth:`Rig.poses <leafwind.motion.Rig.poses>` (compiled; ``jit=False``: the numpy
        reference)."""
        return self.rig.poses(self.times() if times is None else times, jit=jit)

    def wind_field(self, points: ArrayLike, times: ArrayLike) -> NDArray[np.float64]:
        """The scene's gust field at ground points ``(P, 2)`` (x, z) and ``times`` (T,):
        ``(P, T, 3)``, what it adds to the X, Y and R noise of a leaf there
        (:meth:`leafwind.motion.Wind.field` with the scene's loop and noise methods, so
        at a leaf's petiole base it is that leaf's gust term)."""
        c = self.config
        p = self.motion_params
        with self.keys("wind"):
            return self.wind.field(points, times, method=tuple(getattr(p, ax).method
                                                                for ax in AXES),
                                   loop=c.duration if c.loop else None)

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
        fs = self.rig.flutter
        n = self.rig.leaves.n
        out["flutter_amplitude"] = (np.zeros((n, 4)) if fs is None else
                                    np.stack([fs.pitch, fs.twist, fs.bend, fs.curl], -1))
        out["flutter_pivot"] = (self.leaf_spec.petiole_length * np.asarray(self.leaf_scale)
                                * np.ones(n))
        out["lamina_frame"] = np.array(self.leaf_spec.lamina_frame)
        drives = self.rig.leaves.drives
        for k, ax in enumerate(AXES):
            ch = drives[k].bank[0]
            out[f"beta_{ax}"] = np.array(ch.beta)
            out[f"period_{ax}"] = np.array(ch.period)
            out[f"phase_{ax}"] = np.array(ch.phase)
        # Every bank channel of every axis (rows X, Y, R; NaN / -1 past an axis's bank).
        kmax = max(len(d.bank) for d in drives)
        bank = {name: np.full((len(AXES), kmax), np.nan)
                for name in ("beta", "period", "phase", "rate")}
        seed = np.full((len(AXES), kmax), -1, dtype=np.int64)
        anchored = np.zeros((len(AXES), kmax), dtype=np.bool_)
        for k, d in enumerate(drives):
            for j, ch in enumerate(d.bank):
                bank["beta"][k, j], bank["period"][k, j] = ch.beta, ch.period
                bank["phase"][k, j], bank["rate"][k, j] = ch.phase, ch.rate
                seed[k, j] = -1 if ch.seed is None else ch.seed
                anchored[k, j] = ch.anchored
        for name, arr in bank.items():
            out[f"bank_{name}"] = arr
        out["bank_seed"] = seed
        out["bank_anchored"] = anchored
        out["bank_size"] = np.array([len(d.bank) for d in drives], dtype=np.int64)
        out["bank_index"] = np.stack([d.index for d in drives], -1).astype(np.int64)
        out["bank_offset"] = np.stack([d.offset for d in drives], -1)
        out.update(self._gust_parameters())
        return out

    def _gust_parameters(self) -> dict[str, NDArray]:
        # The gust field as the leaves read it (docs/poses.md): enough to rebuild it.
        drives = self.rig.leaves.drives
        w = self.wind
        kmax = max(1, *(len(d.gust_lattice) for d in drives))
        seeds = np.full((len(AXES), kmax), -1, dtype=np.int64)
        for k, d in enumerate(drives):
            for j, ch in enumerate(d.gust_lattice):
                seeds[k, j] = ch.seed
        first = next((d for d in drives if d.gust_lattice), None)
        return {
            "gust_length": np.array(w.correlation_length),
            "gust_spacing": np.array(w.gust_spacing),
            "gust_weight": np.array([d.gust_weight for d in drives]),
            "gust_seed": seeds,
            "gust_period": np.array([d.gust_lattice[0].period if d.gust_lattice else np.nan
                                     for d in drives]),
            "gust_node": (drives[0].gust_node if first is None else first.gust_node)
            .astype(np.int64),
            "gust_frac": drives[0].gust_frac if first is None else first.gust_frac,
            "gust_delay": drives[0].delay,
        }


def load_scene(path: str | Path | None = None) -> Scene:
    """Read, validate and build a scene file; None: the embedded default."""
    cfg = load_scene_config(path)
    return Scene(cfg, base_dir=Path(path).parent if path is not None else None, source=path)
