"""OpenUSD export: the leaves as one point instancer, the branches as another (or as
animated ``Xform`` prims).

Written through Pixar's ``usd-core`` (``pip install 'leafwind[usd]'``). The stage (see
``docs/usd.md`` for the full description and the figures):

``/leafwind`` (the default prim, an ``Xform`` at the identity)
    Stage metadata: ``upAxis = "Y"``, ``metersPerUnit = 1``, ``timeCodesPerSecond =
    framesPerSecond = fps``, time codes ``0 … N`` (time code ``k`` is ``t = k / fps``,
    the glTF export's key times).
``/leafwind/branches`` (``branches="instanced"``, the default; a ``UsdGeomPointInstancer``
at the identity)
    Prototypes ``Prototypes/bark_<j>``, the tapered tubes the glTF export and the
    renderer draw (one per taper), instance ``b`` = branch ``b`` (``ids``; the primvar
    ``leafwind:parent`` holds its parent branch, −1 for a root), static ``scales =
    (radius, radius, length)``, time-sampled world ``positions`` and ``orientationsf``
    (so the instance transform is ``Poses.branch · diag(r, r, length)``), velocities and
    angular velocities as the leaves'.
``/leafwind/branch_<b>`` (``branches="xforms"``; nested as leafwind's hierarchy: a
branch is a child of its parent branch)
    ``xformOp:translate`` (double3) and ``xformOp:orient`` (quatf), time-sampled: the
    branch in its parent's frame, so ``ComputeLocalToWorldTransform`` is
    ``Poses.branch``. Its child ``bark`` is the tapered tube, scaled by ``xformOp:scale =
    (radius, radius, length)``. Each branch costs two scalar time samples per key, which
    USD's crate writer packs one by one: the slow layout, for editing single branches.
``/leafwind/leaves`` (a ``UsdGeomPointInstancer``, at the identity)
    Prototypes ``Prototypes/lamina`` (index 0) and ``Prototypes/petiole`` (index 1), the
    glTF export's shared meshes. Instances ``0 … L − 1`` are the laminae, ``L … 2L − 1``
    the petioles of the same leaves; ``ids`` are ``i`` and ``L + i`` for leaf ``i`` (the
    leaf index of ``leafwind poses``), and the per-instance primvar ``leafwind:leaf``
    holds ``i`` for both parts. Time-sampled ``positions``, ``orientationsf`` (float
    quaternions, signs continuous between samples), ``scales``, ``velocities`` and
    ``angularVelocities``.

    Lamina ``i``'s instance transform is ``Poses.world[i] · diag(s_i, s_i, s_i, 1)``, as
    the renderer and the glTF export draw it (``s_i`` = ``Scene.leaf_scale``, the leaf's
    size; ``scales`` holds it), so with unit scales it is exactly poses.npz's ``world``.
    Petiole ``i``'s is ``Poses.base[i] · P · diag(s_i, s_i, s_i · λ)``: its base stays on
    the twig and its end on the moving lamina. When the lamina is displaced (S ≠ 0) the
    straight petiole's length changes by the factor λ (a few per cent at most); the
    instancer carries that stretch exactly, as a non-uniform scale along the petiole's
    axis, the way the glTF export's petiole nodes do.

Velocities (m/s) and angular velocities (degrees/s, world frame) at a sample are the
forward differences to the next sample (the last sample repeats the one before it, or the
first one's in a loop). USD's ``ComputeInstanceTransformsAtTime`` then reproduces linear
interpolation of positions and slerp of orientations between samples exactly, and
renderers get motion blur that follows the baked motion. USD does not interpolate
``scales`` when it extrapolates by velocity: between samples a petiole's stretch holds the
earlier sample's (``save_usd(velocities=False)`` interpolates everything linearly).

Only ``orientationsf`` is written (the classic ``orientations`` is half precision, about
1e-3 rad); which readers need the half one: ``docs/usd.md``.

``tolerance`` (metres) drops time samples as the glTF export does, but a USD array
attribute shares its time samples between every instance, and USD computes an instance
from the positions' sample at or before the time with the orientations and scales of that
same sample, so all of them keep one set of samples: a sample is dropped only where it is
reproduced for every leaf and every attribute (:func:`leafwind.export.keyframes.reduce_keys_shared`,
over windows of keys so that memory stays bounded); instanced branches share one set of
samples the same way, Xform branches are reduced per branch. A looping scene's last
sample equals its first.

The instancers' samples are made a window of keys at a time by compiled kernels
(:mod:`leafwind.export._usd_kernels`) as time-major float32 rows and set on the layer one
array per attribute per sample; the stage is built on its own file's layer and saved
there.
"""

from __future__ import annotations

import ctypes
import os
import shutil
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind import __version__
from leafwind._budget import MAX_LEAF_FRAMES, check_estimate, memory_budget
from leafwind._gltf import remove_old_sides, side_name
from leafwind._io import FileSet, check_writable, temp_folder
from leafwind._validate import check_int
from leafwind.errors import ExportError
from leafwind.export._bake import (
    BRANCH_SLICES,
    _bake_branches,
    _close_loop,
    _loop_flag,
    _nearest_rigid,
    _reach,
    bark_tapers,
    branch_world,
    check_options,
    key_times,
    leaf_texture_beside,
    leaf_tracks,
)
from leafwind.export._usd_kernels import in_threads, instance_rows, reused, split
from leafwind.export.keyframes import MAX_SPAN, quat_continuous, reduce_keys, reduce_keys_shared
from leafwind.scene.budget import export_estimate

__all__ = ["BRANCH_LAYOUTS", "USD_SUFFIXES", "check_usd_path", "require_usd", "save_usd"]

USD_SUFFIXES = (".usda", ".usdc", ".usd", ".usdz")

#: Instance-keys baked at once (a lamina or petiole or branch at a key; about 500 bytes
#: each): fresh arrays for a few keys at a time cost their page faults again and again.
_WINDOW_KEYS = 1 << 18

#: Leaf-keys held at once while reducing keys: windows of ``_REDUCE_KEYS // leaves``
#: keys (at least 3), about 140 bytes each.
_REDUCE_KEYS = 1 << 17

INSTALL = "pip install 'leafwind[usd]'"


def _pxr() -> Any:
    try:
        import pxr  # noqa: F401
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdUtils, Vt
    except ImportError:
        raise ExportError(f"USD export needs usd-core: {INSTALL}") from None
    return Gf, Sdf, Usd, UsdGeom, UsdShade, UsdUtils, Vt


#: Per VtArray type: whether a fresh one's elements can be filled in place (see
#: :func:`vt_rows`), probed once per process.
_VT_IN_PLACE: dict[Any, bool] = {}


def _vt_in_place(make: Any, k: int) -> bool:
    """Probe ``make`` (a VtArray type of ``k`` floats per element), once: a fresh array
    exposes its own elements, contiguous float32, through the buffer protocol, and the
    bytes copied there make the array ``make.FromNumpy`` makes of them."""
    ok = _VT_IN_PLACE.get(make)
    if ok is None:
        try:
            probe = np.arange(4 * k, dtype=np.float32).reshape(4, k) * 0.75 - 2.0
            arr = _filled(make, probe)
            ok = arr is not None and bool(arr == make.FromNumpy(probe))
        except Exception:  # any surprise: the documented FromNumpy
            ok = False
        _VT_IN_PLACE[make] = ok
    return ok


def _filled(make: Any, rows: NDArray[np.float32]) -> Any:
    """A fresh ``make`` VtArray of ``len(rows)`` elements with ``rows``' bytes copied into
    its own storage, or None where its buffer is not that storage, contiguous, of that
    size."""
    arr = make(rows.shape[0])
    view = np.asarray(arr)
    if (view.shape != rows.shape or view.dtype != rows.dtype or view.flags.owndata
            or not view.flags.c_contiguous or view.nbytes != rows.nbytes):
        return None
    ctypes.memmove(view.__array_interface__["data"][0], rows.ctypes.data, rows.nbytes)
    return arr


def vt_rows(make: Any, rows: NDArray[np.float32]) -> Any:
    """``make.FromNumpy(rows)`` for a float32 (m, k) array and a vector or quaternion
    VtArray type ``make`` (``Vt.Vec3fArray``, ``Vt.QuatfArray``), built faster:
    ``FromNumpy`` converts element by element (about 2 GB/s, a tenth of a USD bake at
    few keys), while a fresh VtArray of ``m`` elements is unshared and contiguous, so the
    bytes are copied in at once (a memcpy, through its address: the buffer USD shows is
    read-only). ``FromNumpy`` itself where the probe (:func:`_vt_in_place`) finds
    otherwise or ``rows`` is not C-contiguous float32."""
    if not (rows.ndim == 2 and rows.dtype == np.float32 and rows.flags.c_contiguous
            and _vt_in_place(make, rows.shape[1])):
        return make.FromNumpy(rows)
    arr = _filled(make, rows)
    return make.FromNumpy(rows) if arr is None else arr


def require_usd() -> None:
    """Raise :class:`ExportError` with the install line where usd-core is missing."""
    _pxr()


def check_usd_path(path: str | os.PathLike[str], name: str = "output") -> Path:
    """``path`` if it ends in .usda, .usdc, .usd or .usdz and is not a folder."""
    p = Path(path)
    if p.suffix.lower() not in USD_SUFFIXES:
        raise ExportError(param=name, value=str(path),
                          allowed="a .usda, .usdc, .usd or .usdz file")
    if p.is_dir():
        raise ExportError(param=name, value=str(path), allowed="a file, not a directory")
    if not p.stem:
        raise ExportError(param=name, value=str(path),
                          allowed="a file name before the suffix")
    return p


# --------------------------------------------------------------------------- samples
def _quat_xyzw(m: NDArray) -> NDArray[np.float64]:
    from leafwind.motion import quat_from_mat

    return quat_from_mat(m)


def _leaf_samples(scene: Any, times: NDArray[np.float64], lo: int, hi: int,
                  att: NDArray | None, *, prev: NDArray | None = None,
                  branch: NDArray | None = None, jit: bool | None = None,
                  scratch: dict | None = None,
                  out: tuple[NDArray, NDArray, NDArray] | None = None
                  ) -> tuple[NDArray, NDArray, NDArray]:
    """Instance positions (2L, n, 3), orientations (2L, n, 4; x, y, z, w) and scales
    (2L, n, 3) at keys ``lo:hi``: the laminae, then the petioles. Each rotation track's
    signs are continuous from ``prev`` (2L, 4), the key before ``lo`` (else w ≥ 0 at the
    first key). ``att``: the attachments made rigid (as the glTF export's leaf nodes;
    only the numpy path reads them).

    Compiled (the default with numba): the glTF bake's one pass from the drives to the
    leaf-frame tracks (``lamina_tracks_into``: the lamina ``local · F`` and the straight
    petiole), then each leaf placed by ``base = branch · attachment`` (the pose kernels'
    own inputs; the attachments are rigid to rounding, so ``att`` is theirs; ``branch``:
    the branch frames at these keys, if known), the lamina at ``base · t`` turned
    ``q(base) ⊗ q``, the petiole at the base turned ``q(base) ⊗ petiole``
    (``_track_instances``). ``jit=False``: the numpy reference. ``scratch``:
    a dict that keeps the compiled pass's temporaries from one call to the next (windows
    of one size reuse them rather than page in fresh ones). ``out``: the three arrays to
    write, (2L, d + n, k) each, the keys at ``d …`` (``d`` keys left for the caller: the
    USD bake's key carried from the window before); returned as given.
    """
    from leafwind.export._usd_kernels import get_usd_kernels
    from leafwind.motion._kernels import get_kernels

    rig = scene.rig
    t = times[lo:hi]
    scale = np.asarray(scene.leaf_scale, dtype=np.float64)
    kern = None if jit is False else get_kernels()
    ukern = None if kern is None else get_usd_kernels()
    if ukern is not None and rig._engine().jit:
        eng = rig._engine()
        n, nt = len(rig.leaves), t.size
        branch = eng.branch_world(t) if branch is None else branch
        scale = np.ascontiguousarray(scale)
        pl = float(scene.leaf_spec.petiole_length)
        if out is None:
            pos, scl = np.empty((2 * n, nt, 3)), np.empty((2 * n, nt, 3))
            quat = np.empty((2 * n, nt, 4))
        else:
            pos, quat, scl = out
        has_prev = prev is not None
        prev_a = prev if has_prev else np.zeros((1, 4))
        pool = {} if scratch is None else scratch

        # The glTF export's one pass from the drives to the leaf-frame tracks (threaded by
        # the engine), then each leaf placed by its base, a part of the leaves per thread.
        lam_t, lam_r, pet_r, pet_s = (reused(pool, name, (n, nt, k)) for name, k in (
            ("lam_t", 3), ("lam_r", 4), ("pet_r", 4), ("pet_s", 3)))
        eng.lamina_tracks_into(np.ascontiguousarray(t), 0, n, scale, pl, lam_t, lam_r, pet_r,
                               pet_s)
        bw = np.ascontiguousarray(branch)
        edges = split(n, n * nt)

        def part(k: int) -> None:
            ukern["track_instances"](lam_t, lam_r, pet_r, pet_s, eng._att12, eng._bidx, bw,
                                     scale, prev_a, has_prev, int(edges[k]),
                                     int(edges[k + 1]), 0, n, pos.shape[1] - nt, pos, quat,
                                     scl)

        in_threads(part, len(edges) - 1, pool="motion")
        return pos, quat, scl
    if att is None:
        att = _nearest_rigid(rig.attachment)
    local, pet, pet_s = leaf_tracks(scene, t, jit=jit)
    branch_m = rig.branches.poses(t)                                  # (B, n, 4, 4)
    base = branch_m[rig.branch_index] @ att[:, None]                # (L, n, 4, 4)
    world = base @ local
    del local
    pet_w = base @ pet
    del pet
    lam_s = np.broadcast_to(scale[:, None, None], (*world.shape[:2], 3))
    pos = np.concatenate([world[..., :3, 3], base[..., :3, 3]])
    quat = np.concatenate([_quat_xyzw(world), _quat_xyzw(pet_w)])
    res = pos, _continuous(quat, prev), np.concatenate([lam_s, pet_s])
    if out is None:
        return res
    for dst, src in zip(out, res, strict=True):
        dst[:, dst.shape[1] - src.shape[1]:] = src
    return out


def _continuous(quat: NDArray, prev: NDArray | None) -> NDArray:
    """:func:`quat_continuous` along axis 1, starting from ``prev`` (m, 4) if given."""
    if prev is None:
        return quat_continuous(quat)
    return quat_continuous(np.concatenate([prev[:, None], quat], 1))[:, 1:]


def _branch_samples(scene: Any, times: NDArray[np.float64], frames: NDArray | None,
                    prev: NDArray | None, *, jit: bool | None = None
                    ) -> tuple[NDArray, NDArray]:
    """World positions (B, n, 3) and orientations (B, n, 4; signs continuous from
    ``prev``) of every branch at ``times``; ``frames``: :func:`branch_world` there (the
    compiled path), else the numpy reference from ``BranchSet.poses``."""
    from leafwind.export._usd_kernels import get_usd_kernels

    ukern = None if jit is False or frames is None else get_usd_kernels()
    if ukern is not None:
        m, nt = frames.shape[:2]
        pos, quat = np.empty((m, nt, 3)), np.empty((m, nt, 4))
        has_prev = prev is not None
        ukern["frame_instances"](np.ascontiguousarray(frames),
                                 prev if has_prev else np.zeros((1, 4)), has_prev, pos, quat)
        return pos, quat
    world = scene.rig.branches.poses(times)
    return world[..., :3, 3].copy(), _continuous(_quat_xyzw(world), prev)


def _windows(n_keys: int, size: int) -> Iterator[tuple[int, int]]:
    """Key windows ``[a, b]`` (inclusive) of ``size`` keys, each starting on the last
    key of the one before, covering ``0 … n_keys − 1``."""
    a = 0
    while a < n_keys - 1:
        b = min(n_keys - 1, a + size - 1)
        yield a, b
        a = b


def _qmul(a: NDArray, b: NDArray) -> NDArray:
    """Hamilton products ``a · b`` of (x, y, z, w) quaternions."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], -1)


def _angular_velocity(q0: NDArray, q1: NDArray, dt: float) -> NDArray:
    """World-frame angular velocity (degrees / s) turning ``q0`` into ``q1`` in ``dt``."""
    conj = q0 * np.array([-1.0, -1.0, -1.0, 1.0])
    d = _qmul(q1, conj)
    d *= np.where(d[..., 3:] < 0, -1.0, 1.0)
    s = np.linalg.norm(d[..., :3], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, d[..., 3:])
    axis = d[..., :3] / np.where(s > 0, s, 1.0)
    return axis * np.degrees(angle) / dt


# --------------------------------------------------------------------------- stage
def _mesh(stage: Any, path: str, mesh: Any, *, st: bool, double_sided: bool) -> Any:
    """A ``Mesh`` prim of a leafwind mesh: triangles, vertex normals, no subdivision, its
    extent; ``st``: the uvs (v flipped: glTF's origin is top-left, USD's bottom-left)."""
    from pxr import Sdf, UsdGeom, Vt

    m = UsdGeom.Mesh.Define(stage, path)
    pts = np.ascontiguousarray(mesh.positions, dtype=np.float32)
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(mesh.normals,
                                                                     dtype=np.float32)))
    m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    idx = np.ascontiguousarray(mesh.indices, dtype=np.int32).reshape(-1)
    m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(idx))
    m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(idx.size // 3, 3, np.int32)))
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    m.CreateDoubleSidedAttr(double_sided)
    m.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(0), pts.max(0)])))
    if st:
        uv = np.array(mesh.uvs, dtype=np.float32)
        uv[:, 1] = 1.0 - uv[:, 1]
        pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                  UsdGeom.Tokens.vertex)
        pv.Set(Vt.Vec2fArray.FromNumpy(uv))
    return m


def _materials(stage: Any, texture: str | None) -> dict[str, Any]:
    """``leaf`` (textured, alpha cut-out), ``petiole`` and ``bark`` UsdPreviewSurfaces;
    ``texture`` None: the texture's ``file`` input made but not set (:func:`build_stage`
    sets it once the texture is painted)."""
    from pxr import Gf, Sdf, UsdShade

    looks = "/leafwind/Looks"
    stage.DefinePrim(looks, "Scope")
    out = {}
    for name, color, rough in (("leaf", None, 0.7), ("petiole", (0.30, 0.38, 0.16), 0.8),
                               ("bark", (0.23, 0.17, 0.11), 0.95)):
        mat = UsdShade.Material.Define(stage, f"{looks}/{name}")
        surf = UsdShade.Shader.Define(stage, f"{looks}/{name}/surface")
        surf.CreateIdAttr("UsdPreviewSurface")
        surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(rough)
        surf.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
        mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        if color is not None:
            surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
        else:
            st_name = mat.CreateInput("frame:stPrimvarName", Sdf.ValueTypeNames.String)
            st_name.Set("st")
            reader = UsdShade.Shader.Define(stage, f"{looks}/{name}/st")
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).ConnectToSource(st_name)
            reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
            tex = UsdShade.Shader.Define(stage, f"{looks}/{name}/texture")
            tex.CreateIdAttr("UsdUVTexture")
            file_in = tex.CreateInput("file", Sdf.ValueTypeNames.Asset)
            if texture is not None:
                file_in.Set(Sdf.AssetPath(texture))
            tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
                reader.ConnectableAPI(), "result")
            for wrap in ("wrapS", "wrapT"):
                tex.CreateInput(wrap, Sdf.ValueTypeNames.Token).Set("clamp")
            tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
            tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
            tex.CreateOutput("a", Sdf.ValueTypeNames.Float)
            surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
                tex.ConnectableAPI(), "rgb")
            surf.CreateInput("opacity", Sdf.ValueTypeNames.Float).ConnectToSource(
                tex.ConnectableAPI(), "a")
            surf.CreateInput("opacityThreshold", Sdf.ValueTypeNames.Float).Set(0.5)
        out[name] = mat
    return out


def _bind(prim: Any, mat: Any) -> None:
    from pxr import UsdShade

    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)


def build_stage(scene: Any, *, texture: str | Callable[[], str],
                duration: float | None = None,
                fps: float | None = None, tolerance: float | None = None,
                loop: bool | None = None,
                velocities: bool = True, branches: str = "instanced",
                progress: Callable[[int, int], None] | None = None,
                layer: Any = None) -> Any:
    """The USD stage of ``scene`` (``Usd.Stage``), its texture at ``texture`` (an asset
    path, relative to the file the stage is saved as, or a function that returns it,
    called once the motion is sampled: a texture painted meanwhile), built on ``layer``
    (an empty ``Sdf.Layer``; default a new one in memory). Options as :func:`save_usd`."""
    _, Sdf, Usd, UsdGeom, _, _, Vt = _pxr()
    from leafwind.geometry import leaf_meshes, petiole_mesh
    duration, fps, tolerance = check_options(scene, duration, fps, tolerance, loop, progress)
    if not isinstance(velocities, bool):
        raise ExportError(param="velocities", value=velocities, allowed="True or False")
    check_branch_layout(branches)
    times, _ = key_times(duration, fps)
    fps = float(fps)
    n_keys = times.size
    rig = scene.rig
    n_l = len(rig.leaves)
    loop = _loop_flag(rig, float(times[-1]), loop)

    stage = Usd.Stage.CreateInMemory() if layer is None else Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(n_keys - 1)
    root = UsdGeom.Xform.Define(stage, "/leafwind")
    stage.SetDefaultPrim(root.GetPrim())
    info: dict[str, Any] = {"generator": f"leafwind {__version__}",
                            "duration": float(times[-1]), "fps": fps,
                            "seed": int(scene.config.seed), "keys": int(n_keys), "loop": loop}
    if tolerance is not None:
        info["tolerance"] = tolerance
    stage.GetRootLayer().customLayerData = {"leafwind": info}
    mats = _materials(stage, None if callable(texture) else texture)

    scale = np.asarray(scene.leaf_scale, dtype=np.float64)
    reach_b, reach_l = _reach(scene, times, scale)
    tapers = bark_tapers(scene)
    tubes = {float(k): petiole_mesh(1.0, float(k), 1.0, BRANCH_SLICES) for k in np.unique(tapers)}
    branch_writer = None
    if branches == "xforms":
        _branches(stage, scene, times, loop, tolerance, reach_b, mats["bark"],
                  [tubes[float(k)] for k in tapers])
    elif len(rig.branches):
        branch_writer = _branch_instancer(stage, scene, tapers, tubes, mats["bark"], reach_b,
                                          tolerance=tolerance, velocities=velocities)
    parts = leaf_meshes(scene.leaf_spec, sides="upper")
    inst = UsdGeom.PointInstancer.Define(stage, "/leafwind/leaves")
    stage.DefinePrim("/leafwind/leaves/Prototypes", "Scope")
    lam = _mesh(stage, "/leafwind/leaves/Prototypes/lamina", parts["lamina"],
                st=True, double_sided=True)
    pet = _mesh(stage, "/leafwind/leaves/Prototypes/petiole", parts["petiole"],
                st=False, double_sided=False)
    _bind(lam.GetPrim(), mats["leaf"])
    _bind(pet.GetPrim(), mats["petiole"])
    inst.CreatePrototypesRel().SetTargets([lam.GetPath(), pet.GetPath()])
    inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(
        np.repeat(np.arange(2, dtype=np.int32), n_l)))
    inst.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.arange(2 * n_l, dtype=np.int64)))
    leaf_pv = UsdGeom.PrimvarsAPI(inst).CreatePrimvar(
        "leafwind:leaf", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
    leaf_pv.Set(Vt.IntArray.FromNumpy(np.tile(np.arange(n_l, dtype=np.int32), 2)))
    leaf_writer = None
    if n_l:
        rot_tol = None if tolerance is None else np.tile(tolerance / np.maximum(1.0, reach_l), 2)
        bounds = _bounds([parts["lamina"], parts["petiole"]], np.repeat([0, 1], n_l))
        leaf_writer = _InstancerSamples(inst, bounds=bounds, velocities=velocities,
                                        tolerance=tolerance, rot_tol=rot_tol)
    if leaf_writer is not None or branch_writer is not None:
        _sample_instancers(scene, times, loop, leaf_writer, branch_writer, progress)
    if callable(texture):
        from pxr import UsdShade

        UsdShade.Shader.Get(stage, "/leafwind/Looks/leaf/texture").GetInput("file").Set(
            Sdf.AssetPath(texture()))
    return stage


BRANCH_LAYOUTS = ("instanced", "xforms")


def check_branch_layout(branches: Any) -> str:
    """``branches`` if it is one of :data:`BRANCH_LAYOUTS`."""
    if not isinstance(branches, str) or branches not in BRANCH_LAYOUTS:
        raise ExportError(param="branches", value=branches,
                          allowed=" or ".join(repr(b) for b in BRANCH_LAYOUTS))
    return branches


def _bounds(meshes: list[Any], index: NDArray) -> tuple[NDArray, NDArray]:
    """The box centre and half sides, (m, 3) each, of the prototype ``meshes[index[i]]``
    of each instance ``i``."""
    boxes = np.array([[np.min(m.positions, axis=0), np.max(m.positions, axis=0)]
                      for m in meshes], dtype=np.float64)[index]       # (m, 2, 3)
    return 0.5 * (boxes[:, 0] + boxes[:, 1]), 0.5 * (boxes[:, 1] - boxes[:, 0])


def _branch_instancer(stage: Any, scene: Any, tapers: NDArray, tubes: dict[float, Any],
                      bark_mat: Any, reach_b: NDArray, *, tolerance: float | None,
                      velocities: bool) -> _InstancerSamples:
    """``/leafwind/branches``: every branch as an instance of its bark tube (one
    prototype per taper), in world space, scales ``(radius, radius, length)``."""
    from pxr import Sdf, UsdGeom, Vt

    rig = scene.rig
    inst = UsdGeom.PointInstancer.Define(stage, "/leafwind/branches")
    stage.DefinePrim("/leafwind/branches/Prototypes", "Scope")
    keys = sorted(tubes)
    protos = []
    for j, k in enumerate(keys):
        m = _mesh(stage, f"/leafwind/branches/Prototypes/bark_{j}", tubes[k], st=False,
                  double_sided=False)
        _bind(m.GetPrim(), bark_mat)
        protos.append(m.GetPath())
    inst.CreatePrototypesRel().SetTargets(protos)
    index = np.searchsorted(np.asarray(keys), np.asarray(tapers, dtype=np.float64))
    n_b = len(rig.branches)
    inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(index.astype(np.int32)))
    inst.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.arange(n_b, dtype=np.int64)))
    parent = UsdGeom.PrimvarsAPI(inst).CreatePrimvar(
        "leafwind:parent", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
    parent.Set(Vt.IntArray.FromNumpy(np.asarray(rig.branches.parent, dtype=np.int32)))
    radius = 0.5 * np.asarray(rig.branches.thickness, dtype=np.float64)
    scales = np.stack([radius, radius, np.asarray(rig.branches.length, np.float64)], -1)
    rot_tol = None if tolerance is None else tolerance / np.maximum(1.0, reach_b)
    return _InstancerSamples(inst, bounds=_bounds([tubes[k] for k in keys], index),
                             velocities=velocities, tolerance=tolerance, rot_tol=rot_tol,
                             scales=scales)


def _branches(stage: Any, scene: Any, times: NDArray, loop: bool, tolerance: float | None,
              reach_b: NDArray, bark_mat: Any, unit: list[Any]) -> None:
    from pxr import Gf, Sdf, UsdGeom

    rig = scene.rig
    n_b = len(rig.branches)
    if n_b == 0:
        return
    branch_t, branch_r = _bake_branches(rig, times, branch_world(rig, times))
    if loop:
        _close_loop((branch_t,), (branch_r,))
    parent = rig.branches.parent
    paths: list[str] = [""] * n_b
    order = _topological(parent)
    radius = 0.5 * rig.branches.thickness
    rot_tol = None if tolerance is None else tolerance / np.maximum(1.0, reach_b)
    keep_t = _kept(times, branch_t, tolerance, False)
    keep_r = _kept(times, branch_r, rot_tol, True)
    samples: list[tuple[Any, dict[float, Any]]] = []
    for b in order:
        base = "/leafwind" if parent[b] < 0 else paths[parent[b]]
        paths[b] = f"{base}/branch_{b}"
        x = UsdGeom.Xform.Define(stage, paths[b])
        t_op = x.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
        r_op = x.AddOrientOp(UsdGeom.XformOp.PrecisionFloat)
        if np.all(branch_t[b] == branch_t[b, :1]):
            t_op.Set(Gf.Vec3d(*branch_t[b, 0]))
        else:
            attr = t_op.GetAttr()
            kt = keep_t[b]
            samples.append((attr, {float(k): Gf.Vec3d(*v) for k, v in
                                   zip(kt.tolist(), branch_t[b, kt].tolist(), strict=True)}))
        kr = keep_r[b]
        q = branch_r[b][kr]
        q = quat_continuous(q) if q.shape[0] > 1 else q
        q32 = q.astype(np.float32)
        if np.all(q32 == q32[:1]):
            r_op.Set(Gf.Quatf(float(q[0, 3]), *map(float, q[0, :3])))
        else:
            attr = r_op.GetAttr()
            samples.append((attr, {float(k): Gf.Quatf(qk[3], qk[0], qk[1], qk[2])
                                   for k, qk in zip(kr.tolist(), q.tolist(), strict=True)}))
        m = _mesh(stage, f"{paths[b]}/bark", unit[b], st=False,
                  double_sided=False)
        m.AddScaleOp().Set(Gf.Vec3f(float(radius[b]), float(radius[b]),
                                    float(rig.branches.length[b])))
        _bind(m.GetPrim(), bark_mat)
    # On the layer (the attributes exist), in one change block: far cheaper than one
    # UsdAttribute.Set per sample, each with its own change notice.
    layer = stage.GetRootLayer()
    with Sdf.ChangeBlock():
        for attr, values in samples:
            path = attr.GetPath()
            for k, v in values.items():
                layer.SetTimeSample(path, k, v)


def _topological(parent: NDArray) -> list[int]:
    """Branch indices with every parent before its children."""
    done: list[int] = []
    seen = np.zeros(parent.size, dtype=bool)
    for b in range(parent.size):
        chain = []
        c = b
        while c >= 0 and not seen[c]:
            chain.append(c)
            c = int(parent[c])
        for c in reversed(chain):
            seen[c] = True
            done.append(c)
    return done


def _kept(times: NDArray, values: NDArray, tol: Any, rotation: bool) -> list[NDArray]:
    if tol is None or values.shape[1] <= 2:
        return [np.arange(values.shape[1])] * values.shape[0]
    tol_arr = np.broadcast_to(np.asarray(tol, dtype=np.float64), (values.shape[0],))
    return reduce_keys(times, values, tol_arr, rotation=rotation)


class _InstancerSamples:
    """One point instancer's time samples, written a window of keys at a time.

    Every attribute has the same samples (see the module docstring on ``tolerance``).
    ``extent`` holds the instances' prototype boxes (``bounds``: each instance's
    prototype's box centre and half sides, (m, 3) each, at unit scale) as placed at each
    sample, with a spare for between samples (see
    :func:`~leafwind.export._usd_kernels.instance_rows`).
    ``scales`` (m, 3): static scales (written once, not sampled), else None.
    The values go straight to the layer (``Sdf``, in one change block per window), one
    array per attribute per sample.
    """

    def __init__(self, inst: Any, *, bounds: tuple[NDArray, NDArray],
                 velocities: bool,
                 tolerance: float | None, rot_tol: NDArray | None,
                 scales: NDArray | None = None) -> None:
        from pxr import Vt

        self.layer = inst.GetPrim().GetStage().GetRootLayer()
        attrs = {"extent": inst.CreateExtentAttr(), "positions": inst.CreatePositionsAttr(),
                 "orientations": inst.CreateOrientationsfAttr()}
        scl_attr = inst.CreateScalesAttr()
        if scales is None:
            attrs["scales"] = scl_attr
        else:
            scl_attr.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(scales, np.float32)))
        if velocities:
            attrs["velocities"] = inst.CreateVelocitiesAttr()
            attrs["angular"] = inst.CreateAngularVelocitiesAttr()
        self.paths = {k: a.GetPath() for k, a in attrs.items()}
        self.static = None if scales is None else np.asarray(scales, np.float64)[:, None]
        self.bounds, self.velocities = bounds, velocities
        self.pool: dict = {}   # the rows' arrays, reused window after window
        self.tolerance, self.rot_tol = tolerance, rot_tol
        self.carry: tuple[NDArray, NDArray, NDArray | None] | None = None
        self.first: tuple[NDArray, NDArray, NDArray | None] | None = None
        self.first_vel: tuple[NDArray, NDArray] | None = None

    @property
    def prev(self) -> NDArray | None:
        """The orientations of the key before the next window's (signs to continue)."""
        return None if self.carry is None else self.carry[1]

    def window(self, a: int, t: NDArray, pos: NDArray, quat: NDArray, scl: NDArray | None,
               *, last: bool, loop: bool) -> None:
        """Keys ``a … a + K − 1`` (times ``t``, (K,)) of ``pos`` (m, K', 3), ``quat``
        (m, K', 4) and ``scl`` (m, K', 3; None with static scales), where K' is K, or
        K − 1 after the first window (its first key is the one carried from before);
        after the first, K' = K leaves key 0 for the carried key, written here."""
        from pxr import Sdf, Vt

        if self.carry is not None:
            c = self.carry
            if pos.shape[1] == t.size:     # a slot left for the carried key
                pos[:, 0], quat[:, 0] = c[0], c[1]
                if scl is not None:
                    scl[:, 0] = c[2]
            else:
                pos = np.concatenate([c[0][:, None], pos], 1)
                quat = np.concatenate([c[1][:, None], quat], 1)
                if scl is not None:
                    scl = np.concatenate([c[2][:, None], scl], 1)
        if self.first is None:
            self.first = (pos[:, 0].copy(), quat[:, 0].copy(),
                          None if scl is None else scl[:, 0].copy())
        if last and loop:
            pos[:, -1] = self.first[0]
            if scl is not None:
                scl[:, -1] = self.first[2]
            sign = np.where(np.sum(self.first[1] * quat[:, -2], -1) < 0, -1.0, 1.0)
            quat[:, -1] = self.first[1] * sign[:, None]
        if self.tolerance is None:
            kept = np.arange(t.size)
        else:
            # One set for all: USD places an instance from the positions' sample at or
            # before the time and reads orientations and scales at that same sample.
            chans = [(pos, self.tolerance, False), (quat, self.rot_tol, True)]
            if scl is not None:
                chans.append((scl, self.rot_tol, False))
            kept = reduce_keys_shared(t, chans)
        whole = kept.size == t.size
        sub = (lambda x: x) if whole else (lambda x: x[:, kept])
        rows = instance_rows(sub(pos), sub(quat), self.static if scl is None else sub(scl),
                             t[kept], self.bounds, velocities=self.velocities,
                             pool=self.pool)
        if self.first_vel is None and self.velocities:
            self.first_vel = (rows["velocities"][0].copy(), rows["angular"][0].copy())
        if last and loop and self.velocities:
            rows["velocities"][-1], rows["angular"][-1] = self.first_vel
        n_rows = kept.size if last else kept.size - 1
        layer, paths = self.layer, self.paths
        arrays = {"extent": Vt.Vec3fArray, "positions": Vt.Vec3fArray,
                  "orientations": Vt.QuatfArray, "scales": Vt.Vec3fArray,
                  "velocities": Vt.Vec3fArray, "angular": Vt.Vec3fArray}
        with Sdf.ChangeBlock():
            for name, path in paths.items():
                values, make = rows[name], arrays[name]
                for j in range(n_rows):
                    layer.SetTimeSample(path, float(a + int(kept[j])), vt_rows(make, values[j]))
        self.carry = (pos[:, -1].copy(), quat[:, -1].copy(),
                      None if scl is None else scl[:, -1].copy())


def _sample_instancers(scene: Any, times: NDArray, loop: bool,
                       leaves: _InstancerSamples | None, branches: _InstancerSamples | None,
                       progress: Callable[[int, int], None] | None) -> None:
    """The instancers' time samples, a window of keys at a time (bounded memory): the
    leaves' and, with instanced branches, the branches' from the same branch frames."""
    n_keys = times.size
    rig = scene.rig
    n = 2 * len(rig.leaves) + (0 if branches is None else len(rig.branches))
    if leaves is not None and leaves.tolerance is not None:
        size = max(3, min(MAX_SPAN + 1, _REDUCE_KEYS // max(1, n)))
    else:
        size = max(2, _WINDOW_KEYS // max(1, n))
    att = None if rig._engine().jit else _nearest_rigid(rig.attachment)  # numpy path's
    spans = [(a, b, a if k == 0 else a + 1)
             for k, (a, b) in enumerate(_windows(n_keys, size))]
    scratch: dict = {}   # the motion's temporaries, reused window after window
    # The leaves' samples in two sets of arrays, window k in set k % 2 (the motion runs
    # one window ahead), with a slot for the carried key after the first window: no
    # fresh arrays to page in, no concatenation.
    buffers: dict = {}
    n_l = len(rig.leaves)

    def buffer(k: int, keys: int) -> tuple[NDArray, NDArray, NDArray]:
        return tuple(reused(buffers, (k % 2, name), (2 * n_l, keys, w))  # type: ignore
                     for name, w in (("pos", 3), ("quat", 4), ("scl", 3)))

    def motion(k: int) -> tuple[Any, Any]:
        # Signs continue from the window before in this thread (_continue_signs), so that
        # the next window's motion can run while this one's samples are written.
        a, b, lo = spans[k]
        t_new = times[lo:b + 1]
        frames = branch_world(rig, t_new)
        br = None if branches is None else _branch_samples(scene, t_new, frames, None)
        lv = None if leaves is None else _leaf_samples(
            scene, times, lo, b + 1, att, branch=frames, scratch=scratch,
            out=buffer(k, b + 1 - a))
        return br, lv

    if progress is not None:
        progress(0, n_keys)
    # The motion (compiled, the GIL released) one window ahead of USD's authoring.
    with ThreadPoolExecutor(1) as ahead:
        pending = ahead.submit(motion, 0)
        for k, (a, b, lo) in enumerate(spans):
            br, lv = pending.result()
            if k + 1 < len(spans):
                pending = ahead.submit(motion, k + 1)
            last = b == n_keys - 1
            if branches is not None:
                bpos, bquat = br
                branches.window(a, times[a:b + 1], bpos, _continue_signs(bquat, branches.prev),
                                None, last=last, loop=loop)
            if leaves is not None:
                pos, quat, scl = lv
                _continue_signs(quat[:, lo - a:], leaves.prev)
                leaves.window(a, times[a:b + 1], pos, quat, scl, last=last, loop=loop)
            del br, lv
            if progress is not None:
                progress(b + 1, n_keys)


def _continue_signs(quat: NDArray, prev: NDArray | None) -> NDArray:
    """``quat`` (m, K, 4), each track's signs continuous from its own first key, with the
    tracks whose first key turns away from ``prev`` (m, 4) negated, in place: the same as
    continuing the signs from ``prev``."""
    if prev is not None:
        flip = np.einsum("mc,mc->m", prev, quat[:, 0]) < 0
        if flip.any():
            quat[flip] *= -1.0
    return quat


# --------------------------------------------------------------------------- files
def save_usd(path: str | os.PathLike[str], scene: Any, *, duration: float | None = None,
             fps: float | None = None, tolerance: float | None = None,
             loop: bool | None = None, texture_resolution: int = 512,
             velocities: bool = True, branches: str = "instanced",
             progress: Callable[[int, int], None] | None = None,
             max_memory: int | str | None = None,
             max_leaf_frames: int | None = MAX_LEAF_FRAMES) -> list[Path]:
    """Export ``scene`` to ``path`` as an OpenUSD stage (see the module docstring).

    ``.usda`` (text) and ``.usdc`` / ``.usd`` (crate, binary) are written with the leaf
    texture beside them as ``NAME.leaf.HASH.png`` (``scene.usda.leaf.HASH.png``), as one
    set of files; ``.usdz`` is one package with the texture inside. Atomic: the paths are
    checked before any work, and an interrupted or failed export leaves the older files as
    they were.

    Parameters
    ----------
    path : str or os.PathLike
    scene : leafwind.scene.Scene
    duration, fps : float, optional
        Clip length (s) and time samples per second; default the scene's.
    tolerance : float, optional
        Key reduction tolerance, metres (as :func:`leafwind.export.gltf.save_gltf`).
    loop : bool, optional
        Force (True) or forbid (False) last sample = first; None: when the motion loops.
    texture_resolution : int
        Pixels along the leaf texture's longer side (16-8192).
    velocities : bool
        Write ``velocities`` and ``angularVelocities`` (motion blur). USD then computes an
        instance between samples from the sample before it, so positions and rotations
        follow lerp / slerp exactly but ``scales`` hold: the petiole's stretch keeps the
        earlier sample's value (off by its change over one sample, about 1e-4 of its
        length). False: plain linear interpolation of every attribute, no motion blur.
    branches : {"instanced", "xforms"}
        ``"instanced"``: every branch an instance of its bark tube in one point instancer
        (world space; the parent recorded in the primvar ``leafwind:parent``), fast at
        any size. ``"xforms"``: one animated ``Xform`` per branch, nested as leafwind's
        hierarchy, for editing single branches (a scalar sample per branch per key: about
        10× slower on a 20,000-leaf canopy). See ``docs/usd.md``.
    progress : callable, optional
        ``progress(done, total)`` over the time samples baked.
    max_memory : int or str, optional
        Memory budget (bytes, or ``"4G"``); default as
        :func:`leafwind._budget.memory_budget`. USD holds every time sample until the file
        is written: the estimate (:func:`leafwind.scene.budget.export_estimate` with
        ``fmt="usd"``) is checked before any work.
    max_leaf_frames : int, optional
        Work budget, leaves × keys (None: no limit).

    Returns
    -------
    list of Path
        The files written, the stage last.
    """
    target = check_usd_path(path)
    check_writable(target)
    _, Sdf, _, _, _, UsdUtils, _ = _pxr()
    res = check_int("texture_resolution", texture_resolution, lo=16, hi=8192,
                    error=ExportError)
    if not _is_scene(scene):
        raise ExportError(param="scene", value=type(scene).__name__,
                          allowed="a leafwind.scene.Scene")
    check_branch_layout(branches)
    key_times(scene.config.duration if duration is None else duration,
              scene.config.fps if fps is None else fps)           # checked before the budget
    check_estimate(export_estimate(scene, duration=duration, fps=fps, texture_resolution=res,
                                   fmt="usd"),
                   memory_budget(max_memory), max_leaf_frames=max_leaf_frames)
    # The leaf texture painted beside the bake (a scene's first export: ~0.1 s at 512 px),
    # its file and name (a hash of its bytes) settled once the motion is sampled.
    painted = leaf_texture_beside(scene, res)
    suffix = target.suffix.lower()
    sides: list[str] = []

    def texture(folder: Path, add: Callable[[Path], Path] | None = None) -> Callable[[], str]:
        """The stage's texture path, the PNG written beside it (``add``: the FileSet's
        temporary for the side file) when first asked."""
        def path() -> str:
            png = painted()
            # Named after the whole file name: a .gltf or another USD file of the same stem
            # in the folder keeps its own texture when this one replaces an older one.
            sides.append(side_name(f"{target.name}.leaf", png, ".png"))
            (folder / sides[0] if add is None else add(folder / sides[0])).write_bytes(png)
            return f"./{sides[0]}"
        return path

    options = {"duration": duration, "fps": fps,
               "tolerance": tolerance, "loop": loop, "velocities": velocities,
               "branches": branches, "progress": progress}
    if suffix == ".usdz":
        # The set first: it makes the missing folders (and removes them on failure), then
        # the stage and its texture in a folder of their own beside, packaged.
        with FileSet() as fs:
            tmp = fs.add(target, suffix=suffix)
            work = temp_folder(target, target.parent)
            try:
                inner = work / f"{target.stem}.usdc"
                _write_stage(inner, "usdc", scene, {**options, "texture": texture(work)})
                if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(inner)), str(tmp)):
                    raise ExportError(f"cannot write {str(target)!r}: usdz packaging failed")
            finally:
                shutil.rmtree(work, ignore_errors=True)
        return [target]
    with FileSet(finish=lambda: remove_old_sides(target.parent, sides)) as fs:
        tmp = fs.add(target, suffix=suffix)
        _write_stage(tmp, "usda" if suffix == ".usda" else "usdc", scene,
                     {**options, "texture": texture(target.parent, fs.add)})
    return [target.with_name(sides[0]), target]


def _write_stage(path: Path, fmt: str, scene: Any, options: dict[str, Any]) -> None:
    """Build the stage on a layer of its own file and save it there: a crate layer
    written where it was made costs about half of exporting an in-memory stage."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateNew(str(path), args={"format": fmt})
    if not layer:
        raise ExportError(f"cannot write {str(path)!r}: USD could not create the layer")
    build_stage(scene, layer=layer, **options)
    _export(layer, path, fmt)


def _is_scene(scene: Any) -> bool:
    from leafwind.scene import Scene

    return isinstance(scene, Scene)


def _export(layer: Any, path: Path, fmt: str) -> None:
    """Write ``layer`` to ``path``: saved where it was made, else exported."""
    same = os.path.abspath(layer.realPath or "") == os.path.abspath(path)
    if not (layer.Save() if same else layer.Export(str(path), args={"format": fmt})):
        raise ExportError(f"cannot write {str(path)!r}: USD could not export the stage")
