"""glTF 2.0 export of a scene with its motion baked into node transforms.

glTF animates node transforms only, so leafwind's motion is sampled at ``fps`` keys per
second and stored as LINEAR translation / rotation (and, for the petiole, scale) channels
of one animation clip, on a node hierarchy that is leafwind's own (``docs/conventions.md``,
"The hierarchy"):

``branch_<b>`` (one per branch, child of its parent branch; scene roots are the root
branches)
    TRS = the branch's transform in its parent's frame, ``rest_b · R_Y(φY) · R_X(φX)``,
    animated: the branch sway. World = ``Poses.branch``.
``branch_<b>_mesh`` (child of ``branch_<b>``)
    The shared unit branch mesh, scaled (radius, radius, length); static.
``leaf_<i>`` (child of its twig ``branch_<b>``)
    TRS = the attachment (the leaf's frame on its twig, downwind lean included); static.
    World = ``Poses.base``. Move it in Blender and the leaf keeps its motion.
``leaf_<i>_lamina`` (child of ``leaf_<i>``)
    TRS = the leaf's local motion ``T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR)`` of
    equations (9)-(13) (``Poses.local``), animated, times the static size ``scale = s_i``.
    World = ``Poses.world · diag(s, s, s, 1)``, as the renderer draws it.
``leaf_<i>_petiole`` (child of ``leaf_<i>``)
    The straight petiole (``leafwind.motion.mat_petiole_straight``): its base fixed on the
    twig, its end on the moving lamina. Rotation and scale (its stretch along +Z, a few per
    cent at most) are animated; translation is zero. The bent petiole needs a mesh per
    frame, which glTF cannot animate, so it is exported straight.

Every leaf shares one lamina mesh (``sides="upper"``, textured with the embedded PNG of
:func:`leafwind.geometry.texture.leaf_texture`, double-sided material) and one petiole
mesh; every branch shares one unit mesh. With ``bend=True`` the lamina mesh has morph
targets for the blade's bend and curl (:mod:`leafwind.export._morph`) and each
``leaf_<i>_lamina`` node a ``weights`` channel: its vertices are then those of
:func:`leafwind.motion.bend_lamina`, within the fit's error.

Keys sit at ``t_k = k / fps`` for ``k = 0 … N``, ``N = round(duration · fps)``, stored as
float32 (strictly increasing after rounding, else :class:`ExportError`), starting at 0.
Rotations are unit quaternions (x, y, z, w) with signs continuous between keys. When the
duration is a whole multiple of the cycle of every noise channel in the scene (its period;
twice that for an anchored channel, which plays its path then its mirror), the motion
loops and the last key is set equal to the first (``loop=None`` decides this by itself).

Key reduction (``tolerance``, metres): a key is dropped when linear interpolation of the
kept keys reproduces it, per channel: translations within ``tolerance`` metres, rotations
within ``tolerance / max(1 m, reach)`` radians and scales within ``tolerance / max(1 m,
reach)``, where ``reach`` is the distance from the node's origin to the farthest point it
carries; so a dropped key moves no vertex of a node's subtree by more than ``tolerance``
through that channel, and a leaf below D animated ancestors by at most about ``2·D ·
tolerance`` (D ≤ 4 in a canopy).

The bytes are built in memory (:func:`gltf_bytes`); :func:`save_gltf` is the writer.
"""

from __future__ import annotations

import gc
import operator
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager, nullcontext
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl
from numpy.typing import NDArray

from leafwind import __version__
from leafwind._budget import MAX_LEAF_FRAMES, check_estimate, memory_budget
from leafwind._gltf import (
    ARRAY_BUFFER,
    GltfPacker,
    JsonDict,
    JsonList,
    json_entries,
    remove_old_sides,
)
from leafwind._io import check_writable, write_bytes_atomic, write_files_atomic
from leafwind._validate import check_int
from leafwind.errors import ExportError
from leafwind.export._bake import (
    _CHUNK_KEYS,
    BRANCH_SLICES,
    BakedClip,
    _bake_branches,
    _bake_leaves,
    _close_loop,
    _loop_flag,
    _nearest_rigid,
    _quats,
    _reach,
    bake,
    bark_tapers,
    branch_world,
    check_options,
    key_times,
    leaf_texture_beside,
    loop_periods,
)
from leafwind.export.keyframes import quat_continuous, reduce_keys
from leafwind.scene.budget import check_glb_size, export_estimate

__all__ = ["GLTF_SUFFIXES", "BakedClip", "bake", "check_gltf_path", "gltf_bytes", "key_times",
           "loop_periods", "save_gltf", "scene_packer"]

GLTF_SUFFIXES = (".glb", ".gltf")


# --------------------------------------------------------------------------- document
def _materials(p: GltfPacker, texture_png: bytes | Callable[[], bytes]) -> tuple[int, int, int]:
    doc = p.doc
    image = p.add_png(texture_png, "leaf")
    doc.samplers.append(gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR,
                                   wrapS=gl.CLAMP_TO_EDGE, wrapT=gl.CLAMP_TO_EDGE))
    doc.textures.append(gl.Texture(sampler=0, source=image))

    def mat(name: str, color: list[float], rough: float, double: bool,
            tex: int | None = None) -> int:
        pbr = gl.PbrMetallicRoughness(baseColorFactor=color, metallicFactor=0.0,
                                      roughnessFactor=rough)
        if tex is not None:
            pbr.baseColorTexture = gl.TextureInfo(index=tex)
        doc.materials.append(gl.Material(name=name, pbrMetallicRoughness=pbr,
                                         doubleSided=double, alphaMode=gl.OPAQUE))
        return len(doc.materials) - 1

    return (mat("leaf", [1.0, 1.0, 1.0, 1.0], 0.7, True, 0),
            mat("petiole", [0.30, 0.38, 0.16, 1.0], 0.8, False),
            mat("bark", [0.23, 0.17, 0.11, 1.0], 0.95, False))


def _meshes(p: GltfPacker, scene: Any, mats: tuple[int, int, int],
            targets: Any = None) -> tuple[int, int, NDArray[np.intp]]:
    """Mesh indices: the lamina, the petiole, and each branch's bark tube (one mesh per
    taper of :func:`bark_tapers`; one named ``branch`` where all share it). ``targets``:
    the lamina's bend morph targets (:class:`leafwind.export._morph.BendTargets`)."""
    from leafwind.geometry import leaf_meshes, petiole_mesh

    parts = leaf_meshes(scene.leaf_spec, sides="upper")
    tapers = bark_tapers(scene)
    kinds, which = np.unique(tapers, return_inverse=True)
    bark = [(f"branch_taper_{k:.2f}" if kinds.size > 1 else "branch",
             petiole_mesh(1.0, float(k), 1.0, BRANCH_SLICES), mats[2]) for k in kinds]
    out = []
    for name, mesh, m in (("leaf_lamina", parts["lamina"], mats[0]),
                          ("leaf_petiole", parts["petiole"], mats[1]), *bark):
        uvs = mesh.uvs if m == mats[0] else None  # only the lamina is textured
        prim = p.add_mesh_primitive(mesh.positions, mesh.normals, uvs, mesh.indices,
                                    material=m)
        extra: dict[str, Any] = {}
        if targets is not None and name == "leaf_lamina":
            prim.targets = [gl.Attributes(
                POSITION=p.add_accessor(np.asarray(dp, dtype=np.float32), minmax=True,
                                        target=ARRAY_BUFFER),
                NORMAL=p.add_accessor(np.asarray(dn, dtype=np.float32), target=ARRAY_BUFFER))
                for dp, dn in zip(targets.positions, targets.normals, strict=True)]
            extra = {"weights": [0.0] * len(targets.powers),
                     "extras": {"targetNames": targets.names,
                                "leafwind": {"bend": "weights = bend^i * curl^j",
                                             "powers": [list(q) for q in targets.powers],
                                             "max_error_m": targets.error}}}
        p.doc.meshes.append(gl.Mesh(name=name, primitives=[prim], **extra))
        out.append(len(p.doc.meshes) - 1)
    return out[0], out[1], np.asarray(out[2:], dtype=np.intp)[which]


def _bend_targets(scene: Any) -> Any:
    """The lamina's bend morph targets for ``scene`` (its leaves' range of bend and
    curl), or None where its leaves do not bend (no flutter, or bend = 0)."""
    from leafwind.export._morph import bend_targets
    from leafwind.geometry import leaf_meshes

    fl = scene.rig.flutter
    if fl is None:
        return None
    b_max, c_max = float(np.max(fl.bend, initial=0.0)), float(np.max(fl.curl, initial=0.0))
    if b_max == 0.0 and c_max == 0.0:
        return None
    mesh = leaf_meshes(scene.leaf_spec, sides="upper")["lamina"]
    return bend_targets(mesh.positions, mesh.normals, scene.leaf_spec.lamina_frame, b_max,
                        c_max)


def _f32(a: NDArray) -> NDArray[np.float32]:
    return np.ascontiguousarray(a, dtype=np.float32)


def _unit32(q: NDArray) -> NDArray[np.float32]:
    q32 = _f32(q / np.linalg.norm(q, axis=-1, keepdims=True))
    return q32


def _static(values: NDArray) -> NDArray[np.bool_]:
    """Channels (C, T, k) whose stored float32 keys are all equal: no animation needed."""
    v = _f32(values)
    return np.all(v == v[:, :1], axis=(1, 2))


def _prepare(times: NDArray, values: NDArray, tol: Any, is_rot: bool,
             stored: NDArray[np.float32] | None = None
             ) -> tuple[NDArray[np.bool_], list[NDArray | None]]:
    """Which channels (C, T, k) are static, and the kept key indices of each (None: all).
    ``stored``: the values as stored (:func:`_stored`), made here when None."""
    static = _static(values if stored is None else stored)
    keep: list[NDArray | None] = [None] * len(values)
    moving = np.flatnonzero(~static)
    if tol is not None and moving.size:
        tol_arr = np.broadcast_to(np.asarray(tol, dtype=np.float64), (len(values),))
        kept = reduce_keys(times, values[moving], tol_arr[moving], rotation=is_rot)
        for c, k in zip(moving, kept, strict=True):
            # Reduced keys need their own time accessor (about 150 bytes of JSON and 4 per
            # key): keep every key where that costs more than the dropped values save.
            if k.size * (values.shape[2] + 1) * 4 + 150 < times.size * values.shape[2] * 4:
                keep[c] = k
    return static, keep


#: The static transforms of leaf frames (always text) in the JSON: 9 significant digits
#: (about 1e-9 relative, finer than the float32 keys below them; a repr costs 3-4x).
_G = "%.9g"

_is_none = partial(operator.is_, None)

#: pygltflib.Node's field order: a node's JsonDict keeps its keys in it (same bytes);
#: ``weights`` (static morph weights, ``bend=True``), which pygltflib's Node lacks (its
#: reader drops it), before the name.
_NODE_KEYS = ("mesh", "skin", "rotation", "translation", "scale", "children", "matrix",
              "camera", "weights", "name")


def _set_static(node: JsonDict, path: str, value: list[float]) -> None:
    """``node[path] = value``, the node's keys kept in pygltflib's order."""
    node[path] = value
    items = [(k, node[k]) for k in _NODE_KEYS if k in node]
    node.clear()
    node.update(items)


def _emit(p: GltfPacker, anim: gl.Animation, t32: NDArray, node: JsonDict, index: int,
          path: str, v: NDArray, static: bool, keep: NDArray | None, is_rot: bool,
          v32: NDArray | None = None, inp: int | None = None) -> int | None:
    """One channel: a static node property, or a sampler + channel of the animation.

    ``v32``: the channel's values as stored (float32, unit quaternions), converted and
    checked finite with the rest of its chunk; ``inp``: the accessor of every key time
    (made here when a channel keeping every key first needs it). Returns ``inp``.
    """
    if static:
        val = v[0] / np.linalg.norm(v[0]) if is_rot else v[0]
        _set_static(node, path, [float(x) for x in val])
        return inp
    if keep is None:   # every key: in the accessor run's view, as _emit_chunk stores it
        if inp is None:
            inp = p.add_accessor(t32, minmax=True, dedupe=True)
        keys = inp
        if v32 is None:
            v32 = _stored(v[None], is_rot)[0]
        if path == "weights":   # a SCALAR accessor of keys × targets
            v32 = v32.reshape(-1, 1)
        # In the view of the accessor run it follows, as _emit_chunk stores it; a copy, as
        # the packer keeps it (not the whole chunk's values).
        out = p.add_accessor_in_run(v32.copy())
    else:
        v = v[keep]
        if is_rot:  # kept neighbours must stay continuous in sign
            v = quat_continuous(v)
        keys = p.add_accessor(t32[keep], minmax=True, dedupe=True)
        out = p.add_accessor(_unit32(v) if is_rot else _f32(v).reshape(
            -1, 1 if path == "weights" else v.shape[-1]))
    # Their JSON text (the JsonDicts' in pygltflib's field order, as _emit_chunk writes
    # it), not objects or dicts: one leaf has up to four of each, walked by json.dumps.
    anim.samplers.append(f'{{"input":{keys},"interpolation":"LINEAR","output":{out}}}')
    anim.channels.append(f'{{"sampler":{len(anim.samplers) - 1},"target":{{"node":{index},'
                         f'"path":"{path}"}}}}')
    return inp


def _emit_chunk(p: GltfPacker, anim: gl.Animation, t32: NDArray, nodes: list[JsonDict],
                lo: int, prepared: list[tuple], stored: list[NDArray[np.float32]],
                inp: int | None) -> int | None:
    """A chunk of leaves whose moving channels keep every key: what :func:`_emit` does leaf
    by leaf, channel by channel (the same document and bytes), with one accessor run.

    ``prepared``: per channel kind ``(first node, path, values (L, T, k), (static, keep),
    is_rot)``; ``stored``: the values as stored; ``inp``: the accessor of every key time
    (None: not made yet). Returns it.
    """
    for first, path, values, (static, _), is_rot in prepared:
        for j in np.flatnonzero(static).tolist():
            _emit(p, anim, t32, nodes[first + lo + j], first + lo + j, path, values[j], True,
                  None, is_rot)
    moving = np.stack([~static for *_, (static, _), _ in prepared], axis=1)  # (L, kinds)
    if not moving.any():
        return inp
    if inp is None:
        inp = p.add_accessor(t32, minmax=True, dedupe=True)
    n_l, n_t = moving.shape[0], t32.size
    # Per kind: elements and components of an accessor (weights: a SCALAR of keys ×
    # targets), and the values per key (what the buffer holds, leaf by leaf).
    per_key = np.array([v.shape[2] for v in stored])
    weights = np.array([path == "weights" for _, path, *_ in prepared])
    counts = np.where(weights, n_t * per_key, n_t)
    widths = np.where(weights, 1, per_key)
    # The moving channels' values leaf by leaf, kind by kind: _emit's order in the buffer.
    flat = np.concatenate([v.reshape(n_l, -1) for v in stored], axis=1)
    data = flat.reshape(-1) if moving.all() else flat[np.repeat(moving, n_t * per_key, axis=1)]
    leaf, kind = np.nonzero(moving)  # row-major: the same order
    firsts = np.array([f for f, *_ in prepared])
    paths = [path for _, path, *_ in prepared]
    s0 = len(anim.samplers)
    sampler = f'{{"input":{inp},"interpolation":"LINEAR","output":%d}}'
    channel = '{"sampler":%d,"target":{"node":%d,"path":"%s"}}'
    if moving.all():
        # Every leaf has every kind: one template per leaf, its paths written in.
        k = len(prepared)
        first = p.add_accessor_run(data, counts[kind], widths[kind], period=k)
        out = np.arange(first, first + leaf.size).reshape(n_l, k).T
        anim.samplers += _runs(",".join([sampler] * k), n_l, leaf.size, *out)
        cols = [c for j in range(k) for c in (np.arange(s0 + j, s0 + leaf.size, k),
                                               firsts[j] + lo + np.arange(n_l))]
        anim.channels += _runs(",".join(channel.replace('"%s"', f'"{path}"')
                                        for path in paths), n_l, leaf.size, *cols)
        return inp
    first = p.add_accessor_run(data, counts[kind], widths[kind])
    # The JSON text of _emit's JsonDicts, filled from the index columns at once.
    anim.samplers += json_entries(sampler, leaf.size, np.arange(first, first + leaf.size),
                                  run=True)
    anim.channels += json_entries(channel, leaf.size, np.arange(s0, s0 + leaf.size),
                                  firsts[kind] + lo + leaf,
                                  np.array(paths)[kind].tolist(), run=True)
    return inp


def _runs(template: str, blocks: int, entries: int, *columns: Any) -> list[Any]:
    """``entries`` entries of a JsonList written as ``blocks`` fills of a template of
    ``entries / blocks`` of them: one JsonRun, then None for each of the others."""
    run = json_entries(template, blocks, *columns, run=True)
    return [run[0], *[None] * (entries - 1)] if run else []


def _stored(values: NDArray, is_rot: bool) -> NDArray[np.float32]:
    """A chunk's channels (C, T, k) as stored, checked finite once for all of them.
    Rotations come unit already (``quat_from_mat`` and the compiled quaternions divide
    by the norm), so they are rounded as they are."""
    v32 = _f32(values)
    if not np.isfinite(v32).all():
        raise ExportError("accessor values must be finite")
    return v32


def _in_order(jobs: list[Callable[[], Any]], pool: ThreadPoolExecutor | None) -> Iterator[Any]:
    """The jobs' results in order; with a pool, the first job starts now and each next one
    while the caller works on the result before it."""
    if pool is None or not jobs:
        return (job() for job in jobs)
    ahead = pool.submit(jobs[0])

    def results() -> Iterator[Any]:
        nonlocal ahead
        for job in jobs[1:]:
            done = ahead.result()
            ahead = pool.submit(job)
            yield done
        yield ahead.result()

    return results()


def _emit_all(p: GltfPacker, anim: gl.Animation, t32: NDArray, nodes: list[Any],
              lo: int, prepared: list[tuple], inp: int | None,
              stored: list[NDArray[np.float32]] | None = None) -> int | None:
    """Every channel of a chunk of nodes (``prepared`` and ``stored`` as for
    :func:`_emit_chunk`; ``stored`` made here when None): as one accessor run where every
    key of every moving channel is kept, else one by one, node by node. Returns the
    accessor of every key time (``inp``, made when first needed)."""
    if stored is None:
        stored = [_stored(values, is_rot) for _, _, values, _, is_rot in prepared]
    if all(all(map(_is_none, keep)) for *_, (_, keep), _ in prepared):
        return _emit_chunk(p, anim, t32, nodes, lo, prepared, stored, inp)
    for j in range(len(stored[0])):
        for (first, path, values, (static, keep), is_rot), v32 in zip(
                prepared, stored, strict=True):
            node = first + lo + j
            inp = _emit(p, anim, t32, nodes[node], node, path, values[j], bool(static[j]),
                        keep[j], is_rot, v32[j], inp)
    return inp


def scene_packer(scene: Any, *, duration: float | None = None, fps: float | None = None,
                 tolerance: float | None = None, loop: bool | None = None,
                 texture_resolution: int = 512, bend: bool = False,
                 leaves_per_chunk: int | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 max_memory: int | str | None = None,
                 max_leaf_frames: int | None = MAX_LEAF_FRAMES) -> GltfPacker:
    """The glTF document of ``scene`` with its motion baked (bytes not yet laid out).

    The leaves are baked, reduced and packed a chunk at a time, so memory stays bounded by
    the chunk plus the output; the bytes do not depend on the chunk size.

    Parameters
    ----------
    scene : leafwind.scene.Scene
    duration, fps : float, optional
        Clip length (s) and keys per second; default the scene's.
    tolerance : float, optional
        Key reduction tolerance, metres (see the module docstring); None keeps every key.
    loop : bool, optional
        Force (True) or forbid (False) last key = first key; None: when the motion loops.
    texture_resolution : int
        Pixels along the leaf texture's longer side (16-8192).
    bend : bool
        Carry the blade's bend and curl (:func:`leafwind.motion.bend_lamina`) as morph
        targets of the lamina mesh with animated weights per lamina node
        (:mod:`leafwind.export._morph`: a polynomial fit, within 1 % of the lamina's
        length); nothing is added where the scene's leaves do not bend.
    leaves_per_chunk : int, optional
        Leaves baked at once; default about 32768 leaf-keys' worth.
    progress : callable, optional
        Called as ``progress(done, total)`` with leaves baked so far: once with 0 when
        the baking starts, then after each chunk (the library prints nothing itself).
    max_memory : int or str, optional
        Memory budget (bytes, or ``"4G"``); default: ``LEAFWIND_MEMORY_BUDGET``, else
        half of the memory this process may use (:func:`leafwind._budget.memory_budget`).
    max_leaf_frames : int, optional
        Work budget, leaves × keys (default :data:`leafwind._budget.MAX_LEAF_FRAMES`;
        None: no limit).

    Before the scene is built, what the export will need is estimated from its settings
    (:func:`leafwind.scene.budget.export_estimate`) and a
    :class:`~leafwind._budget.BudgetError` names the figure past either budget.

    Returns
    -------
    GltfPacker
        Call ``.glb()`` or ``.gltf_files(stem)`` for the bytes.
    """
    duration, fps, tolerance = check_options(scene, duration, fps, tolerance, loop, progress)
    res = check_int("texture_resolution", texture_resolution, lo=16, hi=8192, error=ExportError)
    if not isinstance(bend, bool):
        raise ExportError(param="bend", value=bend, allowed="True or False")
    times, t32 = key_times(duration, fps)
    check_estimate(export_estimate(scene, duration=duration, fps=fps, texture_resolution=res,
                                   bend=bend),
                   memory_budget(max_memory), max_leaf_frames=max_leaf_frames)
    if leaves_per_chunk is None:
        leaves_per_chunk = max(1, _CHUNK_KEYS // times.size)
    chunk = check_int("leaves_per_chunk", leaves_per_chunk, lo=1, hi=10**9, error=ExportError)
    rig = scene.rig
    n_b, n_l = len(rig.branches), len(rig.leaves)
    loop = _loop_flag(rig, float(times[-1]), loop)
    scale = np.asarray(scene.leaf_scale, dtype=np.float64)
    if not np.isfinite(scale).all():  # JSON has no NaN
        raise ExportError(param="scene", value="leaf sizes that are not finite",
                          allowed="finite leaf sizes")
    reach_b, reach_l = _reach(scene, times, scale)
    rot_tol_b = None if tolerance is None else tolerance / np.maximum(1.0, reach_b)
    rot_tol_l = None if tolerance is None else tolerance / np.maximum(1.0, reach_l)
    # The leaf texture painted beside the bake (a scene's first export: ~0.1 s at 512 px,
    # numpy and zlib, much of it without the GIL), its bytes taken when the file is laid
    # out; a later export of the scene finds it painted.
    texture = leaf_texture_beside(scene, res)
    targets = _bend_targets(scene) if bend else None
    bw = branch_world(rig, times)  # once, for the branches and every chunk of leaves
    # Node indices: branches, branch meshes, leaf frames, laminae, petioles.
    nb, nbm, nlf, nla, npe = 0, n_b, 2 * n_b, 2 * n_b + n_l, 2 * n_b + 2 * n_l

    def prepared_tracks(kinds: list[tuple]) -> tuple[list[tuple], list[NDArray[np.float32]]]:
        """``(first node, path, values, tolerance, is_rot)`` per channel kind → the
        prepared channels and their values as stored, for :func:`_emit_all`."""
        stored = [_stored(values, is_rot) for _, _, values, _, is_rot in kinds]
        return [(first, path, values, _prepare(times, values, tol, is_rot, v32), is_rot)
                for (first, path, values, tol, is_rot), v32 in zip(kinds, stored,
                                                                   strict=True)], stored

    def branch_tracks() -> tuple[list[tuple], list[NDArray[np.float32]]]:
        branch_t, branch_r = _bake_branches(rig, times, bw)
        if loop:
            _close_loop((branch_t,), (branch_r,))
        return prepared_tracks([(nb, "translation", branch_t, tolerance, False),
                                (nb, "rotation", branch_r, rot_tol_b, True)])

    def leaf_chunk(lo: int, hi: int) -> tuple[list[tuple], list[NDArray[np.float32]]]:
        """The tracks of leaves lo:hi, prepared and as stored: compiled kernels and numpy,
        most of it without the GIL, so it runs in a worker while the JSON is written."""
        tr = _bake_leaves(scene, times, lo, hi, loop, bend=targets is not None)
        rtol = None if rot_tol_l is None else rot_tol_l[lo:hi]
        kinds = [(nla, "translation", tr["lamina_t"], tolerance, False),
                 (nla, "rotation", tr["lamina_r"], rtol, True)]
        if targets is not None:   # every key kept: the weights are not metres
            kinds.append((nla, "weights", targets.weights(tr["bend"]), None, False))
        return prepared_tracks([*kinds, (npe, "rotation", tr["petiole_r"], rtol, True),
                                (npe, "scale", tr["petiole_s"], rtol, False)])

    bounds = [(lo, min(n_l, lo + chunk)) for lo in range(0, n_l, chunk)]
    # The tracks a job ahead in a worker thread, while this one writes the document and
    # the JSON of the job before, where the motion engine may use more than one thread
    # (the same bytes: each job is computed alone; memory: two chunks at most).
    ahead = rig._engine().threads > 1
    with ThreadPoolExecutor(1) if ahead else nullcontext() as pool:
        tracks = _in_order([branch_tracks, *(partial(leaf_chunk, lo, hi) for lo, hi in bounds)],
                           pool)
        att = _nearest_rigid(rig.attachment)
        leaf_t, leaf_r = att[:, :3, 3], _quats(att[:, None])[:, 0]

        p = GltfPacker(generator=f"leafwind {__version__}")
        doc = p.doc
        mats = _materials(p, texture)
        m_lamina, m_petiole, m_branch = _meshes(p, scene, mats, targets)

        children: list[list[int]] = [[nbm + b] for b in range(n_b)]
        for b, par in enumerate(rig.branches.parent):
            if par >= 0:
                children[par].append(nb + b)
        for i, b in enumerate(rig.branch_index):
            children[b].append(nlf + i)
        radius = 0.5 * rig.branches.thickness
        # Branch nodes as JsonDicts, keys in pygltflib.Node's order (_NODE_KEYS): the same
        # bytes as objects, and their static properties set in place. Leaf frames (never
        # changed) as their JSON text; the laminae and petioles chunk by chunk, when it is
        # known which of them get static properties. tolist: Python floats.
        nodes = JsonList(JsonDict(children=children[b], name=f"branch_{b}") for b in range(n_b))
        lengths = rig.branches.length.tolist()
        nodes += [JsonDict(mesh=int(m), scale=[r, r, length], name=f"branch_{b}_mesh")
                  for b, (m, r, length) in enumerate(zip(m_branch.tolist(), radius.tolist(),
                                                         lengths, strict=True))]
        ids = np.arange(n_l)
        nodes += json_entries(f'{{"rotation":[{_G},{_G},{_G},{_G}],"translation":[{_G},{_G},{_G}],'
                              '"children":[%d,%d],"name":"leaf_%d"}', n_l, *leaf_r.T, *leaf_t.T,
                              nla + ids, npe + ids, ids, run=True)
        nodes += [None] * (2 * n_l)
        doc.nodes = nodes
        roots = np.flatnonzero(rig.branches.parent < 0)
        doc.scenes = [gl.Scene(name="leafwind", nodes=[nb + int(b) for b in roots])]
        doc.scene = 0

        anim = gl.Animation(name="wind", samplers=JsonList(), channels=JsonList())
        # Channels in node order (each branch, then each leaf's lamina and petiole), so that
        # the bytes are the same whatever the chunk size.
        prepared, stored = next(tracks)
        inp_all = _emit_all(p, anim, t32, nodes, 0, prepared, None, stored)
        del prepared, stored
        if progress is not None:
            progress(0, n_l)
        # As json.dumps writes the laminae that are JsonDicts; three times per lamina node.
        scale_text = list(map(repr, scale.tolist()))
        lamina_text = f'{{"mesh":{m_lamina},"scale":[%s,%s,%s],"name":"leaf_%d_lamina"}}'
        petiole_text = f'{{"mesh":{m_petiole},"name":"leaf_%d_petiole"}}'
        n_lam = 2 if targets is None else 3   # the laminae's channel kinds, then petioles'
        for (lo, hi), (prepared, stored) in zip(bounds, tracks, strict=True):
            # The chunk's lamina and petiole nodes: JsonDicts where a static property is
            # set on them, else their JSON text.
            for first, kinds, text, columns, obj in (
                    (nla, prepared[:n_lam], lamina_text, (scale_text[lo:hi],) * 3,
                     lambda i: JsonDict(mesh=m_lamina, scale=[float(scale[i])] * 3,
                                        name=f"leaf_{i}_lamina")),
                    (npe, prepared[n_lam:], petiole_text, (),
                     lambda i: JsonDict(mesh=m_petiole, name=f"leaf_{i}_petiole"))):
                # Only static properties are set on these nodes (_emit, either path).
                as_dict = np.any([static for *_, (static, _), _ in kinds], axis=0)
                part = json_entries(text, hi - lo, *columns, np.arange(lo, hi),
                                    run=not as_dict.any())
                for j in np.flatnonzero(as_dict).tolist():
                    part[j] = obj(lo + j)
                nodes[first + lo:first + hi] = part
            inp_all = _emit_all(p, anim, t32, nodes, lo, prepared, inp_all, stored)
            del prepared, stored
            if progress is not None:
                progress(hi, n_l)
    if anim.channels:
        doc.animations = [anim]
    info: dict[str, Any] = {"duration": float(times[-1]), "fps": float(fps),
                            "seed": int(scene.config.seed), "keys": int(times.size),
                            "loop": loop}
    if tolerance is not None:
        info["tolerance"] = tolerance
    doc.extras = {"leafwind": info}
    return p


# --------------------------------------------------------------------------- bytes, files
def check_gltf_path(path: str | os.PathLike[str], name: str = "output") -> Path:
    """``path`` if it ends in .glb or .gltf and is not a folder, else an ExportError."""
    p = Path(path)
    if p.suffix.lower() not in GLTF_SUFFIXES:
        raise ExportError(param=name, value=str(path), allowed="a .glb or .gltf file")
    if p.is_dir():
        raise ExportError(param=name, value=str(path), allowed="a file, not a directory")
    if not p.stem:
        raise ExportError(param=name, value=str(path),
                          allowed="a file name before the suffix")
    return p


def gltf_bytes(scene: Any, *, fmt: str = "glb", stem: str = "scene",
               **options: Any) -> dict[str, bytes]:
    """The files of the export as ``{file name: bytes}``, nothing written.

    ``fmt="glb"``: ``{stem}.glb`` alone. ``fmt="gltf"``: ``{stem}.gltf`` (JSON) last, the
    buffer ``{stem}.HASH.bin`` and the texture ``{stem}_leaf.HASH.png`` (HASH: of the
    file's bytes, :func:`leafwind._gltf.side_name`). ``options`` go to
    :func:`scene_packer`.
    """
    if fmt not in ("glb", "gltf"):
        raise ExportError(param="fmt", value=fmt, allowed="'glb' or 'gltf'")
    if fmt == "glb":
        return {f"{stem}.glb": b"".join(_glb_parts(scene, options))}
    with _gc_paused():
        return scene_packer(scene, **options).gltf_files(stem)


def _glb_parts(scene: Any, options: dict[str, Any]) -> list[Any]:
    """The ``.glb`` of ``scene`` as pieces (:meth:`GltfPacker.glb_parts`), its size
    checked first from the estimate where every key is kept."""
    bend = options.get("bend") is True
    if options.get("tolerance") is None or bend:   # the bend's weights keep every key
        check_glb_size(export_estimate(scene, duration=options.get("duration"),
                                       fps=options.get("fps")), bend=bend,
                       reduced=options.get("tolerance") is not None)
    with _gc_paused():
        return scene_packer(scene, **options).glb_parts()


@contextmanager
def _gc_paused() -> Iterator[None]:
    """The cyclic garbage collector off while the document is built: it holds about 30
    objects per leaf, none in a cycle, and each collection would walk them all again
    (about a third of the packing time of a 2,000-leaf canopy). Restored after."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def save_gltf(path: str | os.PathLike[str], scene: Any, **options: Any) -> list[Path]:
    """Export ``scene`` to ``path`` (.glb: one file; .gltf: with .bin and .png beside it).

    Both are atomic. A .gltf is written with its side files as one set
    (:class:`leafwind._io.FileSet`): their names carry a hash of their bytes
    (``scene.HASH.bin``, ``scene_leaf.HASH.png``), so whatever happens (a full disk, a
    signal, another export of the same name at the same time) every .gltf on disk names
    a buffer and images that are there and are its own. Once the new .gltf is in place,
    the earlier versions of its side files are removed. The paths are checked before any
    work. Returns the paths written, the main file last.
    """
    target = check_gltf_path(path)
    check_writable(target)
    fmt = target.suffix.lower().lstrip(".")
    if fmt == "glb":   # the pieces written one after another: no joined copy
        return [write_bytes_atomic(target, _glb_parts(scene, options))]
    files = gltf_bytes(scene, fmt=fmt, stem=target.stem, **options)
    main_name = f"{target.stem}.{fmt}"
    sides = [n for n in files if n != main_name]
    written = write_files_atomic(
        {target: files[main_name], **{target.with_name(n): files[n] for n in sides}},
        finish=lambda: remove_old_sides(target.parent, sides))
    return written[1:] + written[:1]
