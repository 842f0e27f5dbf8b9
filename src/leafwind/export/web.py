"""The live web page: a scene's wind evaluated every frame in the browser, for ever.

:func:`web_payload` packs a scene for the page (GL-free): the packed rig
(:func:`leafwind.motion.pack_rig`) as the pose pass's records, the noise tables of the
exported wind and of every wind preset the page's menu offers, the meshes the native
renderer draws, the leaf textures as PNG, the render camera, and the pose pass's GLSL ES
3.00 sources assembled from the shared ``render/glsl`` files. :func:`save_web` writes it
as one self-contained ``.html`` file (three.js, the module and the data inlined) or as a
folder (``index.html``, ``leafwind-wind.js``, ``leafwind-scene.json`` + ``.bin`` and
three.js's module files). The page's runtime is ``web/leafwind-wind.js``; docs/web.md
documents both.

References
----------
Ota et al., "1/f^β noise-based real-time animation of trees swaying in wind fields",
eqs. (9)-(13): the motion the page's pose pass evaluates.
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind.errors import ExportError, LeafwindError

__all__ = ["THREE_FILES", "THREE_VERSION", "WEB_FORMATS", "WebPayload", "check_web_path",
           "save_web", "web_payload"]

#: The three.js release the page is built and tested with (tools/package.json pins it).
THREE_VERSION = "0.187.0"
#: three.js's files the page imports, as the npm package lays them out (vendored under
#: ``leafwind/web/three/``, with the package's LICENSE).
THREE_FILES = ("build/three.module.js", "build/three.core.js",
               "examples/jsm/controls/OrbitControls.js", "LICENSE")
#: ``leafwind export --format``: ``web`` (a folder), ``html`` (one file).
WEB_FORMATS = ("html", "web")
#: The data file's format tag and version (docs/web.md).
DATA_FORMAT = "leafwind-web"
DATA_VERSION = 1
#: Texels a structural branch's record spans, and the longest chain of structural
#: branches the pass walks (pose_pass.vert's STRUCT_TEXELS, STRUCT_MAX_DEPTH).
STRUCT_TEXELS = 8
STRUCT_MAX_DEPTH = 256
#: The page's runtime module, its page template and three.js: package data.
_WEB_PACKAGE = "leafwind.web"


@dataclass(frozen=True)
class WebPayload:
    """What the page loads: ``header`` (JSON-able: the scene's facts, camera, look,
    presets, GLSL and an index of ``arrays``) and the arrays' bytes, concatenated in the
    index's order (little-endian, each at a 4-byte aligned offset)."""

    header: dict[str, Any]
    arrays: dict[str, NDArray]

    def binary(self) -> bytes:
        """The arrays as one blob, in the order and at the offsets of ``header["arrays"]``."""
        return b"".join(np.ascontiguousarray(a).tobytes() for a in self.arrays.values())

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays.values()))


def _resource(*parts: str) -> Any:
    return resources.files(_WEB_PACKAGE).joinpath(*parts)


def check_web_path(output: str | os.PathLike[str], fmt: str | None = None,
                   name: str = "output") -> str:
    """The format of ``output`` (``"html"`` for a ``.html`` file, ``"web"`` for a folder),
    checked before any work: ``fmt`` (``--format``) must agree with the path."""
    from leafwind._io import check_writable

    p = Path(output)
    is_html = p.suffix.lower() in (".html", ".htm")
    if fmt is not None and fmt not in WEB_FORMATS:
        raise ExportError(param="format", value=fmt, allowed="'web' (a folder) or 'html'")
    if fmt is None:
        fmt = "html" if is_html else "web"
    if fmt == "html":
        if not is_html:
            raise ExportError(param=name, value=str(output),
                              allowed="a .html file (or --format web with a folder)")
        check_writable(p)
    else:
        if is_html or p.suffix:
            raise ExportError(param=name, value=str(output),
                              allowed="a folder for --format web (e.g. site/), not a file")
        if p.exists() and not p.is_dir():
            raise ExportError(param=name, value=str(output),
                              allowed="a folder (a file of that name is in the way)")
        # The folder is built beside it and renamed whole: its parent must take files.
        check_writable(p.parent / "index.html" if p.is_dir() else p, shown=p)
    return fmt


def _mesh_arrays(mesh: Any) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
    verts = np.concatenate([mesh.positions, mesh.normals, mesh.uvs], axis=1)
    return (np.ascontiguousarray(verts, dtype=np.float32),
            np.ascontiguousarray(mesh.indices, dtype=np.uint32).reshape(-1))


def _png_data_url(img: NDArray[np.uint8]) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG", optimize=False)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _check_page_size(leaves: int, nbytes: int) -> None:
    from leafwind import _budget

    limit = _budget.WEB_MAX_BYTES
    if nbytes > limit:
        raise ExportError(param="scene",
                          value=f"{leaves} leaves ({nbytes / 2**20:.1f} MiB of data)",
                          allowed=f"a page of at most {limit / 2**20:.0f} MiB of data "
                                  f"(fewer leaves, or export glTF)")


def _channel_kinds(rig: Any) -> NDArray[np.float32]:
    """Per noise channel row, how a live wind change rescales its period (the page's
    ``chan.w``; the shader ignores it): 0 a flutter channel (wind-free), 1 a leaf, branch
    or sync channel (``period_factor``), 2 a gust lattice node (``max(32, 32·pf)``)."""
    from leafwind.motion.packed import noise_channels

    chans = noise_channels(rig)
    rows = {id(c): i for i, c in enumerate(chans)}
    kinds = np.ones(len(chans), np.float32)
    for d in list(rig.leaves.drives) + list(rig.branches.drives or ()):
        for ch in d.gust_lattice:
            kinds[rows[id(ch)]] = 2
    fs = getattr(rig, "flutter", None)
    for d in (fs.drives if fs is not None else ()):
        for ch in d.bank:
            kinds[rows[id(ch)]] = 0
    return kinds


def _cycles(rig: Any) -> NDArray[np.float32]:
    """Per channel row, its cycle (s) in float64 as two float32s (hi, lo): the page reduces
    long times by whole cycles with it, where float32's cycle would drift 6e-8 of t."""
    from leafwind.motion.packed import noise_channels

    c = np.array([ch.cycle for ch in noise_channels(rig)], dtype=np.float64)
    hi = c.astype(np.float32)
    return np.stack([hi, (c - hi).astype(np.float32)], -1)


def _with_kinds(chan: NDArray, kinds: NDArray) -> NDArray[np.float32]:
    out = np.array(chan, dtype=np.float32)
    out[:, 3] = kinds
    return out


def _preset_tables(scene: Any, exported: Any, side: int) -> list[dict[str, Any]]:
    """Per wind preset, the noise tables and mixes of the scene in that preset's wind (same
    seed, direction, sync and gust lattice): the page's menu cross-fades to them. A preset
    whose channel layout differs from the exported one's, or whose tables are wider than a
    WebGL2 texture (``side``), is left out."""
    from leafwind.motion.packed import pack_rig
    from leafwind.motion.wind import PRESETS

    wind = scene.wind
    out = []
    for name, (_, speed, gust, turb) in PRESETS.items():
        cfg = {"preset": name, "direction": list(wind.direction), "sync": wind.sync,
               "gust_length": float(wind.correlation_length)}
        try:
            sp = scene.with_(wind=cfg)
            pk = pack_rig(sp)
        except LeafwindError:  # a preset this scene cannot take is not offered
            continue
        if pk.noise.shape[0] != exported.noise.shape[0] or pk.noise.shape[1] > side:
            continue
        out.append({"name": name, "speed": speed, "gustiness": gust, "turbulence": turb,
                    "noise": pk.noise, "chan": pk.chan_info, "cycle": _cycles(sp.rig),
                    "leaf_mix": pk.leaf_mix, "twig_mix": pk.twig_mix})
    return out


def web_payload(scene: Any, *, texture_size: int = 512, detail: int = 6,
                presets: bool = True) -> WebPayload:
    """Pack ``scene`` for the web page.

    Parameters
    ----------
    scene : leafwind.scene.Scene
    texture_size : int
        The leaf texture's longer side, pixels.
    detail : int
        The lamina mesh's refinement (``lamina_mesh(detail=...)``, as a render's).
    presets : bool
        Embed every wind preset's noise tables (the page's preset menu).

    Returns
    -------
    WebPayload
        ``arrays``: ``leaf_records (L, 30 or 42)``, ``leaf_pos (L, 4)``, ``twig_records
        (T, 26)``, ``twig_stem (T, 4)``, ``twig_spos (T, 4)``, ``twig_size (T, 4)``,
        ``struct_records (S, 8, 4)``, ``struct_size (S, 4)``, ``twig_index (T,)`` and
        ``struct_index (S,)`` (int32), per wind ``noise_K (C, W, 2)`` and ``chan_K (C, 4)``,
        the meshes' ``mesh_NAME_vertices (V, 8)`` and ``mesh_NAME_indices`` (uint32).
    """
    from leafwind import __version__, _budget
    from leafwind.geometry import lamina_mesh, petiole_mesh
    from leafwind.motion.packed import pack_rig
    from leafwind.render import renderer as R
    from leafwind.render import shaders as S

    rig = scene.rig
    pk = pack_rig(scene)
    n, nb = pk.n_leaves, pk.n_branches
    flutter = pk.flutter_chan is not None
    stride = 9 if flutter else 8  # texels a leaf of the pose output (lamina, petiole, bend)
    side = _budget.WEB_TEXTURE_SIDE
    for what, count, per in (("leaves", n, side // stride), ("leaf-bearing branches",
                             pk.twig_index.size, side // 4),
                             ("structural branches", pk.struct_index.size,
                              side // STRUCT_TEXELS),
                             ("noise channels", pk.noise.shape[0], 1)):  # a row: (C, 1)
        if count > per * side:
            raise ExportError(param="scene", value=f"{count} {what}",
                              allowed=f"at most {per * side} for a WebGL2 page's "
                                      f"{side}-texel textures")
    if pk.noise.shape[1] > side:
        raise ExportError(param="scene", value=f"noise tables of {pk.noise.shape[1]} samples",
                          allowed=f"at most {side} (a noise period under {side // 8} s)")
    look = R.Look()
    amb_sky, amb_ground = R.sky_light(look)
    cfg = scene.config
    size = (int(cfg.output.width), int(cfg.output.height))
    cam = R.scene_camera(scene, size, look)
    bounds = R.scene_bounds(scene)
    layout = scene.layout
    # Live wind (pose_pass.vert's LIVE): the rest positions the gust delays are measured at,
    # and each branch's stem (its base diameter and sway share) for the onset.
    _, s_thick, share, stem = layout.sway_share()
    leaf_pos = np.zeros((n, 4), np.float32)
    leaf_pos[:, :3] = layout.leaf_rest[:, :3, 3]
    stem_info = np.zeros((nb, 4), np.float32)
    stem_info[:, 0], stem_info[:, 1] = s_thick, share
    stem_pos = np.zeros((nb, 4), np.float32)
    stem_pos[:, :3] = layout.branch_rest[stem, :3, 3]
    size_all = np.zeros((nb, 4), np.float32)
    size_all[:, :3] = pk.branch_size[:, :3]
    tw, st = pk.twig_index, pk.struct_index
    srec = pk.struct_records()
    depth = np.zeros(st.size, np.int64)
    for b, parent in enumerate(np.rint(srec[:, 5, 2]).astype(np.int64)):
        depth[b] = 0 if parent < 0 else depth[parent] + 1
    if st.size and depth.max() >= STRUCT_MAX_DEPTH:
        raise ExportError(param="scene", value=f"a chain of {int(depth.max()) + 1} branches",
                          allowed=f"at most {STRUCT_MAX_DEPTH} from a branch to its root "
                                  "(the structural pass's walk)")
    srec[:, 6] = stem_info[st]
    srec[:, 7] = stem_pos[st]
    spec = scene.leaf_spec
    frame = scene.texture_frame
    meshes = {
        "lamina": lamina_mesh(spec.outline, petiole_length=spec.petiole_length, detail=detail,
                              fold=look.fold, curl=look.curl, sides="upper", frame=frame),
        "petiole": petiole_mesh(spec.petiole_base_radius, spec.petiole_top_radius,
                                spec.petiole_length, 8, 1),
        "tube": petiole_mesh(1.0, 1.0, 1.0, 10, 1),
    }
    kinds = _channel_kinds(rig)
    arrays: dict[str, NDArray] = {
        "leaf_records": pk.leaf_records(), "leaf_pos": leaf_pos,
        "twig_records": pk.twig_records(), "twig_stem": stem_info[tw],
        "twig_spos": stem_pos[tw], "twig_size": size_all[tw],
        "struct_records": srec, "struct_size": size_all[st],
        "twig_index": tw.astype(np.int32), "struct_index": st.astype(np.int32),
        "noise_exported": pk.noise, "chan_exported": _with_kinds(pk.chan_info, kinds),
        "cycle_exported": _cycles(rig),
    }
    for name, m in meshes.items():
        arrays[f"mesh_{name}_vertices"], arrays[f"mesh_{name}_indices"] = _mesh_arrays(m)
    # Refused before the presets' rigs are built (each preset's tables at least as large).
    from leafwind.motion.wind import PRESETS

    _check_page_size(n, sum(a.nbytes for a in arrays.values())
                     + presets * len(PRESETS) * (pk.noise.nbytes + pk.chan_info.nbytes))
    wind = scene.wind
    preset_rows = []
    for p in (_preset_tables(scene, pk, side) if presets else []):
        key = p["name"].replace("-", "_")
        names = {}
        for kind, a in (("noise", p["noise"]), ("chan", _with_kinds(p["chan"], kinds)),
                        ("cycle", p["cycle"])):
            # A preset whose arrays are the exported wind's (the scene's own preset) points
            # at those: the page carries each table once.
            same = arrays[f"{kind}_exported"]
            if a.shape == same.shape and a.dtype == same.dtype and np.array_equal(a, same):
                names[kind] = f"{kind}_exported"
            else:
                names[kind] = f"{kind}_{key}"
                arrays[names[kind]] = a
        preset_rows.append({"name": p["name"], "speed": p["speed"],
                            "gustiness": p["gustiness"], "turbulence": p["turbulence"],
                            **names,
                            "leaf_mix": p["leaf_mix"].tolist(),
                            "twig_mix": p["twig_mix"].tolist()})
    _check_page_size(n, sum(a.nbytes for a in arrays.values()))
    index: dict[str, Any] = {}
    offset = 0
    for name, a in arrays.items():
        arrays[name] = a = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))
        index[name] = {"dtype": str(a.dtype.name), "shape": list(a.shape), "offset": offset,
                       "length": int(a.nbytes)}
        offset += a.nbytes
    upper = scene.leaf_texture("upper", resolution=texture_size)
    lower = scene.leaf_texture("lower", resolution=texture_size)
    defs = ["LIVE"]
    leaf_defs = ["PART_LEAF", *(["FLUTTER"] if flutter else []), *defs]
    loop = float(cfg.duration) if cfg.loop else None
    header: dict[str, Any] = {
        "format": DATA_FORMAT, "version": DATA_VERSION, "leafwind": __version__,
        "title": Path(scene.source).stem if getattr(scene, "source", None) else "default scene",
        "three": THREE_VERSION,
        "leaves": n, "branches": nb, "twigs": int(tw.size), "structural": int(st.size),
        "loop": loop, "duration": float(cfg.duration), "fps": float(cfg.fps),
        "size": list(size), "flutter": flutter,
        "flutter_lag": float(pk.flutter_lag), "flutter_step": float(pk.flutter_step),
        "leaf_stride": stride, "leaf_record": int(arrays["leaf_records"].shape[1]),
        "lamina_frame": [float(v) for v in spec.lamina_frame],
        "camera": {"eye": [float(v) for v in cam.eye], "target": [float(v) for v in cam.target],
                   "up": [float(v) for v in cam.up], "fov": float(cam.fov),
                   "near": float(cam.near), "far": float(cam.far)},
        "bounds": bounds.tolist(), "span": float(np.linalg.norm(bounds[1] - bounds[0])),
        "ground_y": R.scene_ground_y(scene, look, bounds), "ground": bool(look.ground),
        "look": {**{k: [float(v) for v in getattr(look, k)] for k in
                    ("sun_direction", "sun_color", "sky_zenith", "sky_horizon",
                     "ground_color", "petiole_color", "bark_color", "leaf_transmission")},
                 "amb_sky": list(amb_sky), "amb_ground": list(amb_ground),
                 "exposure": float(look.exposure), "fog_density": float(look.fog_density)},
        "wind": {"preset": cfg.wind.preset, "speed": float(wind.speed),
                 "direction": [float(v) for v in wind.unit_direction],
                 "gustiness": float(wind.gustiness), "turbulence": float(wind.turbulence),
                 "leaf_mix": pk.leaf_mix.tolist(), "twig_mix": pk.twig_mix.tolist()},
        "presets": preset_rows,
        "glsl": {"pose_leaf": S.source("pose.vert", "es300", *leaf_defs),
                 "pose_twig": S.source("pose.vert", "es300", "PART_TWIG", *defs),
                 "pose_struct": S.source("pose.vert", "es300", "PART_STRUCT", *defs),
                 "pose_frag": S.source("pose.frag", "es300"),
                 "bend": S.glsl_file("bend.glsl")},
        "textures": {"upper": _png_data_url(upper),
                     "lower": None if lower is None else _png_data_url(lower)},
        "arrays": index,
    }
    return WebPayload(header, arrays)


def _three_sources() -> dict[str, bytes]:
    """three.js's vendored files (``THREE_FILES``), by their npm path."""
    return {f: _resource("three", *f.split("/")).read_bytes() for f in THREE_FILES}


def _js_string(text: str) -> str:
    """``text`` as a JS string literal safe inside an inline ``<script>``."""
    return json.dumps(text).replace("</", "<\\/").replace("<!--", "<\\!--")


def _page(payload: WebPayload, *, inline: bool) -> str:
    """The page: ``inline`` embeds three.js, the module and the data (one file), else it
    imports ``./three/...`` and ``./leafwind-wind.js`` and fetches ``leafwind-scene.json``."""
    import html

    template = _resource("page.html").read_text("utf-8")
    title = html.escape(f"leafwind: {payload.header['title']}")
    if inline:
        three = _three_sources()
        # Blob URLs have no base to resolve "./three.core.js" against: the page's import
        # map names it instead (the vendored files themselves stay the npm package's bytes).
        module = three["build/three.module.js"].decode("utf-8").replace(
            "from './three.core.js'", "from 'three/core'")
        modules = {"three": module, "three/core": three["build/three.core.js"].decode("utf-8"),
                   "three/addons/controls/OrbitControls.js":
                       three["examples/jsm/controls/OrbitControls.js"].decode("utf-8"),
                   "leafwind-wind": _resource("leafwind-wind.js").read_text("utf-8")}
        boot = ("window.LEAFWIND_MODULES = {" + ",".join(
            f"{json.dumps(k)}: {_js_string(v)}" for k, v in modules.items()) + "};\n"
            "window.LEAFWIND_DATA = {header: " + _js_string(json.dumps(payload.header)) +
            ", binary: " + _js_string(base64.b64encode(payload.binary()).decode("ascii")) +
            "};\n")
        source = "inline"
    else:
        boot = ("window.LEAFWIND_MODULES = null;\n"
                "window.LEAFWIND_DATA = {url: 'leafwind-scene.json'};\n")
        source = "folder"
    return (template.replace("/*@LEAFWIND_BOOT@*/", boot)
            .replace("@LEAFWIND_SOURCE@", source).replace("@LEAFWIND_TITLE@", title))


def _folder_files(payload: WebPayload) -> dict[str, bytes]:
    files = {"index.html": _page(payload, inline=False).encode("utf-8"),
             "leafwind-wind.js": _resource("leafwind-wind.js").read_bytes(),
             "leafwind-scene.json": json.dumps(payload.header).encode("utf-8"),
             "leafwind-scene.bin": payload.binary()}
    files.update({"three/" + k: v for k, v in _three_sources().items()})
    return files


def save_web(output: str | os.PathLike[str], scene: Any, *, fmt: str | None = None,
             texture_resolution: int = 512, progress: Any = None, **_: Any) -> list[Path]:
    """Write the web page of ``scene``: ``output`` a ``.html`` file (``fmt`` ``"html"``, one
    self-contained file) or a folder (``"web"``). Atomic: the file, or the folder built
    beside it and renamed whole (an earlier folder moved aside, removed once the new one
    is in place). Returns the paths written."""
    from leafwind._io import replace_folder, temp_folder, write_bytes_atomic

    fmt = check_web_path(output, fmt)
    payload = web_payload(scene, texture_size=texture_resolution)
    target = Path(output)
    if fmt == "html":
        return [write_bytes_atomic(target, _page(payload, inline=True).encode("utf-8"))]
    files = _folder_files(payload)
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = temp_folder(target, target.parent)
    try:
        for rel, data in files.items():
            p = stage / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            with open(p, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        os.chmod(stage, 0o755)
        replace_folder(stage, target)
    except OSError as exc:
        shutil.rmtree(stage, ignore_errors=True)
        raise ExportError(f"cannot write {str(output)!r}: {exc.strerror or exc}") from None
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return [target / k for k in ("index.html", "leafwind-wind.js", "leafwind-scene.json",
                                 "leafwind-scene.bin")]
