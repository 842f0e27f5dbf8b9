"""What a scene's jobs will need, estimated from the file before anything is built.

Each function here returns a :class:`leafwind._budget.Estimate` (memory as a sum of parts,
and the work in leaf-frames where a job goes frame by frame) from the scene's settings
alone: the leaf count comes from ``[layout]``, not from building the layout, and a photo's
or texture's size from its header. So a canopy of 10^7 leaves is refused in milliseconds,
not after a minute of building. The numbers are the table in :mod:`leafwind._budget`
(``docs/limits.md``); :func:`leafwind._budget.check_estimate` compares them with a budget.

How each job uses memory, and what it streams:

- building the scene (``scene check``, and every job before it starts): the rig, per leaf;
- ``poses``: the rig and the arrays of the file, per leaf-frame (the file is streamed to
  disk, the arrays are not yet: they grow with the duration);
- ``export``: the rig, the glTF objects per leaf, and the keys per leaf-key (the file);
- ``render`` / ``view``: the rig and the renderer's buffers per leaf, the frame buffers;
  frames stream to the encoder, so memory is flat in the duration (a GIF excepted:
  ffmpeg holds its frames until the palette is made).
"""

from __future__ import annotations

from typing import Any

from leafwind._budget import (
    EXPORT_BEND_BYTES_PER_LEAF_KEY,
    EXPORT_BYTES_PER_LEAF,
    EXPORT_BYTES_PER_LEAF_KEY,
    EXPORT_FILE_BYTES_PER_LEAF_KEY,
    GIF_BYTES_PER_PIXEL,
    POSES_BLOCK_BYTES,
    POSES_BYTES_PER_LEAF,
    RENDER_BYTES_FIXED,
    RENDER_BYTES_PER_LEAF,
    RIG_BYTES_PER_LEAF,
    TEXTURE_BYTES_PER_PIXEL,
    USD_BYTES_PER_LEAF,
    USD_BYTES_PER_LEAF_KEY,
    USD_WINDOW_BYTES,
    Estimate,
    Part,
    check_file_size,
)
from leafwind._inputs import image_part

__all__ = ["check_glb_size", "export_estimate", "frame_count", "leaf_count", "poses_estimate",
           "render_estimate", "scene_estimate"]

TIME_KNOBS = ("duration", "fps")


def _preset(config: Any, scene: Any) -> Any:
    from pathlib import Path

    from leafwind.errors import LeafwindError
    from leafwind.motion._weber_penn import resolve_preset
    from leafwind.scene.config import scene_error

    name = config.layout.preset
    try:
        if name.lower().endswith(".toml"):
            return resolve_preset(Path(scene.base_dir if scene is not None else ".") / name)
        return resolve_preset(name)
    except LeafwindError as exc:  # as Scene.layout reports it
        key = "layout." + (exc.param or "preset")
        source = None if scene is None else scene.source
        if exc.message is not None:
            raise scene_error(key, exc.message, source) from None
        fields = {"allowed": exc.allowed, **({"value": exc.value} if exc.has_value else {})}
        raise scene_error(key, source=source, **fields) from None


def leaf_count(config: Any, scene: Any = None) -> int:
    """Leaves of a scene's ``[layout]``, without building it (a tree preset's file is read,
    relative to ``scene.base_dir``)."""
    c = config.layout
    if c.kind == "single":
        return 1
    if c.kind == "twig":
        return 2 * int(c.pairs)
    if c.kind == "canopy":
        return 1 if c.count is None else int(c.count)
    # A tree: count (per tree) when given, else the preset's leaves (a number in its file).
    per_tree = int(c.count) if c.count is not None else _preset(config, scene).leaves
    if c.kind == "tree":
        return per_tree
    trees = len(c.positions) if c.positions is not None else (c.trees or 5)
    return per_tree * trees


def branch_count(config: Any, scene: Any = None) -> int:
    """Branches of a scene's ``[layout]`` (an upper estimate for trees), without building."""
    c = config.layout
    if c.kind in ("single", "twig"):
        return 1
    if c.kind == "canopy":
        twigs = -(-(1 if c.count is None else int(c.count)) // (2 * int(c.pairs)))
        return 1 + (48 if c.branches is None else int(c.branches)) + twigs
    p = _preset(config, scene)
    per_tree = int(c.count) if c.count is not None else p.leaves
    trees = 1 if c.kind == "tree" else (
        len(c.positions) if c.positions is not None else (c.trees or 5))
    from leafwind.motion._weber_penn import structure_bound

    return trees * (structure_bound(p) + -(-per_tree // (2 * p.pairs)))


def _leaf_knobs(config: Any) -> tuple[str, ...]:
    """The key that sets the leaf count of this layout."""
    kind = config.layout.kind
    return {"single": (), "twig": ("layout.pairs",), "canopy": ("layout.count",),
            "tree": ("layout.count",),
            "grove": ("layout.count", "layout.trees")}[kind]


def frame_count(duration: float, fps: float) -> int:
    """Frames of a render or a poses file: ``max(1, round(duration · fps))``."""
    return max(1, round(float(duration) * float(fps)))


def _image_parts(scene: Any) -> list[Part]:
    """Decoding and tracing ``leaf.photo``, decoding ``leaf.texture`` (from headers; a file
    that cannot be read adds nothing here: building the scene reports it)."""
    c = scene.config.leaf
    parts = [image_part(scene.base_dir / name, key, photo=key == "leaf.photo")
             for key, name in (("leaf.photo", c.photo), ("leaf.texture", c.texture)) if name]
    return [p for p in parts if p is not None]


def _scene_parts(scene: Any) -> list[Part]:
    n = leaf_count(scene.config, scene)
    return [Part(f"scene of {n:,} leaves", n * RIG_BYTES_PER_LEAF, _leaf_knobs(scene.config)),
            *_image_parts(scene)]


def _times(scene: Any, duration: float | None, fps: float | None) -> tuple[float, float]:
    c = scene.config
    return (float(c.duration if duration is None else duration),
            float(c.fps if fps is None else fps))


def scene_estimate(scene: Any) -> Estimate:
    """Building the scene: the rig (layout, motion, noise drives) and the leaf's images."""
    return Estimate("building the scene", tuple(_scene_parts(scene)),
                    leaves=leaf_count(scene.config, scene), leaf_knobs=_leaf_knobs(scene.config))


def poses_estimate(scene: Any, *, duration: float | None = None,
                   fps: float | None = None, dtype: str = "float64") -> Estimate:
    """``leafwind poses``: the scene, the leaf parameters and one tile of leaves × frames
    (the file's arrays are streamed into it a tile at a time, so the memory does not grow
    with the frames; ``dtype`` does not change it)."""
    d, f = _times(scene, duration, fps)
    n, t = leaf_count(scene.config, scene), frame_count(d, f)
    parts = [*_scene_parts(scene),
             Part(f"leaf parameters of {n:,} leaves and a tile being computed",
                  n * POSES_BYTES_PER_LEAF + POSES_BLOCK_BYTES,
                  _leaf_knobs(scene.config))]
    return Estimate("poses", tuple(parts), leaves=n, frames=t, leaf_frames=n * t,
                    leaf_knobs=_leaf_knobs(scene.config))


def export_estimate(scene: Any, *, duration: float | None = None, fps: float | None = None,
                    texture_resolution: int = 512, fmt: str = "gltf",
                    bend: bool = False) -> Estimate:
    """``leafwind export``: the scene, the glTF objects of each leaf (``fmt="usd"``: the
    instancer's arrays), every leaf-key (``round(duration · fps) + 1`` keys; ``bend``:
    with the morph weights of ``--bend``), the leaf texture."""
    d, f = _times(scene, duration, fps)
    n, k = leaf_count(scene.config, scene), frame_count(d, f) + 1
    knobs = (*_leaf_knobs(scene.config), *TIME_KNOBS)
    res = int(texture_resolution)
    usd = fmt == "usd"
    parts = [*_scene_parts(scene),
             Part(f"{'USD instances' if usd else 'glTF nodes'} of {n:,} leaves",
                  n * (USD_BYTES_PER_LEAF if usd else EXPORT_BYTES_PER_LEAF),
                  _leaf_knobs(scene.config)),
             Part(f"{'time samples' if usd else 'keys'} of {n:,} leaves × {k:,} keys",
                  n * k * (USD_BYTES_PER_LEAF_KEY if usd else EXPORT_BYTES_PER_LEAF_KEY),
                  knobs),
             Part(f"leaf texture {res}²", res * res * TEXTURE_BYTES_PER_PIXEL,
                  ("texture_resolution",))]
    if bend and not usd:
        parts.append(Part(f"bend weights of {n:,} leaves × {k:,} keys",
                          n * k * 2 * EXPORT_BEND_BYTES_PER_LEAF_KEY, knobs))
    if usd:
        parts.append(Part("USD baking windows", USD_WINDOW_BYTES, ()))
    return Estimate("export", tuple(parts), leaves=n, frames=k, leaf_frames=n * k,
                    frame_word="keys", leaf_knobs=_leaf_knobs(scene.config))


def export_file_bytes(estimate: Estimate, *, bend: bool = False,
                      reduced: bool = False) -> int:
    """The export's file size when every key is kept (an upper bound with a tolerance);
    ``bend``: with the morph weights of ``--bend``; ``reduced``: the weights alone (what
    a tolerance cannot drop)."""
    per_key = ((0 if reduced else EXPORT_FILE_BYTES_PER_LEAF_KEY)
               + (EXPORT_BEND_BYTES_PER_LEAF_KEY if bend else 0))
    return int(estimate.leaf_frames or 0) * per_key


def check_glb_size(estimate: Estimate, *, names: Any = None, bend: bool = False,
                   reduced: bool = False) -> None:
    """Refuse, before the work, a .glb that keeping every key would make over 4 GiB
    (``reduced``: with a tolerance, the part no tolerance drops, ``bend``'s weights)."""
    check_file_size(estimate, export_file_bytes(estimate, bend=bend, reduced=reduced),
                    knobs=(*estimate.leaf_knobs, *TIME_KNOBS, "tolerance"), names=names)


def render_estimate(scene: Any, *, duration: float | None = None, fps: float | None = None,
                    size: tuple[int, int] | None = None, samples: int = 4,
                    shadow_size: int = 2048, fmt: str = "mp4",
                    what: str = "render") -> Estimate:
    """``leafwind render`` (``what="view"``: the viewer, ``fmt=""``): the scene, the
    renderer's buffers per leaf, the frame buffers (MSAA colour and depth, the frames on
    their way to the encoder), the shadow map; a GIF's frames held by ffmpeg."""
    c = scene.config
    d, f = _times(scene, duration, fps)
    n, t = leaf_count(c, scene), frame_count(d, f)
    w, h = size or (int(c.output.width), int(c.output.height))
    ms = max(1, int(samples))
    parts = [*_scene_parts(scene),
             Part(f"renderer for {n:,} leaves", n * RENDER_BYTES_PER_LEAF + RENDER_BYTES_FIXED,
                  _leaf_knobs(c)),
             Part(f"frame buffers {w}×{h}", w * h * (8 * ms + 24)
                  + int(shadow_size) ** 2 * 4, ("size",))]
    if fmt == "gif":
        gw = min(480, w)
        gh = max(1, round(h * gw / w))
        frames = frame_count(d, min(f, 25.0))
        parts.append(Part(f"GIF frames ffmpeg holds for its palette ({frames:,} × {gw}×{gh}; "
                          f"an .mp4 streams)", frames * gw * gh * GIF_BYTES_PER_PIXEL,
                          TIME_KNOBS))
    if what == "view":
        return Estimate("view", tuple(parts), leaves=n, leaf_knobs=_leaf_knobs(c))
    return Estimate(what, tuple(parts), leaves=n, frames=t, leaf_frames=n * t,
                    leaf_knobs=_leaf_knobs(c))
