"""What every baked export shares: key times, loop detection and the sampled transforms.

The glTF (:mod:`leafwind.export.gltf`) and USD (:mod:`leafwind.export.usd`) exports both
sample leafwind's motion at ``k / fps`` and carry the same transforms: each branch in its
parent's frame, each leaf's attachment on its twig, the lamina's local motion (times its
size) and the straight petiole (rotation, and its stretch as a scale along +Z). The
conventions are in :mod:`leafwind.export.gltf`'s docstring.
"""

from __future__ import annotations

import io
import math
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind.errors import ExportError
from leafwind.export.keyframes import quat_continuous
from leafwind.scene.limits import check_duration, check_fps

__all__ = ["BRANCH_SLICES", "BRANCH_TAPER", "BakedClip", "bake", "bark_tapers", "branch_world",
           "check_options",
           "key_times",
           "lamina_key", "leaf_texture_beside", "leaf_tracks", "loop_periods"]

BRANCH_TAPER = 0.6   # top radius / base radius of the branch mesh (the bark tube)
BRANCH_SLICES = 8


def bark_tapers(scene: Any) -> NDArray[np.float64]:
    """Top/base radius of each branch's bark tube in an export, (B,): the layout's own
    taper (``Layout.branch_top``) on a grid of 1/20, so that a few meshes serve every
    branch; :data:`BRANCH_TAPER` for a layout that gives none."""
    lay = scene.layout
    if lay.branch_top is None:
        return np.full(lay.parent.size, BRANCH_TAPER)
    return np.clip(np.round(np.asarray(lay.branch_top) * 20.0) / 20.0, 0.05, 1.0)


# --------------------------------------------------------------------------- times
def check_options(scene: Any, duration: float | None, fps: float | None,
                  tolerance: float | None, loop: bool | None,
                  progress: Any) -> tuple[float, float, float | None]:
    """The options every exporter takes, checked: ``(duration, fps, tolerance)`` with the
    scene's duration and fps where None was given."""
    from leafwind._validate import check_real
    from leafwind.scene import Scene

    if not isinstance(scene, Scene):
        raise ExportError(param="scene", value=type(scene).__name__,
                          allowed="a leafwind.scene.Scene")
    duration = scene.config.duration if duration is None else duration
    fps = scene.config.fps if fps is None else fps
    if tolerance is not None:
        tolerance = check_real("tolerance", tolerance, lo=0.0, hi=1.0, error=ExportError)
    if loop is not None and not isinstance(loop, bool):
        raise ExportError(param="loop", value=loop, allowed="True, False or None")
    if progress is not None and not callable(progress):
        raise ExportError(param="progress", value=type(progress).__name__,
                          allowed="callable or None")
    return duration, fps, tolerance


def key_times(duration: float, fps: float) -> tuple[NDArray[np.float64], NDArray[np.float32]]:
    """Key times ``k / fps``, ``k = 0 … round(duration · fps)`` (at least 2 keys).

    Returns
    -------
    times : ndarray of shape (N + 1,), float64
        Where the motion is sampled.
    stored : ndarray of shape (N + 1,), float32
        The same, as stored in the file: starts at 0, strictly increasing.
    """
    d = check_duration(duration, "duration", error=ExportError)
    f = check_fps(fps, "fps", error=ExportError)
    n = max(1, round(d * f))
    # Rounding moves each time by at most half the float32 spacing, so keys 1 / fps apart
    # stay strictly increasing wherever the spacing is below 1 / fps (largest at the end).
    if float(np.spacing(np.float32(n / f))) * f >= 1.0:
        raise ExportError(
            f"fps = {f:g} over duration = {d:g} s gives key times float32 cannot tell apart"
        )
    if n > 10_000_000:
        raise ExportError(f"duration · fps must be ≤ 1e7 keys, got {n}")
    t = np.arange(n + 1) / f
    t32 = t.astype(np.float32)
    if t32[0] != 0 or np.any(np.diff(t32) <= 0):  # cannot happen, by the bound above
        raise ExportError(f"key times are not strictly increasing in float32 (fps = {f:g})")
    return t, t32


def loop_periods(rig: Any) -> list[float]:
    """The cycles (s) of every noise channel that drives ``rig`` (leaves and branches):
    when each repeats (:attr:`leafwind.noise.NoiseChannel.cycle`)."""
    from leafwind.motion.packed import noise_channels

    return sorted({float(ch.cycle) for ch in noise_channels(rig)})


def _loops(duration: float, periods: list[float]) -> bool:
    for p in periods:
        r = duration / p
        if round(r) < 1 or abs(r - round(r)) > 1e-9 * max(1.0, r):
            return False
    return True


# --------------------------------------------------------------------------- baking
@dataclass(frozen=True)
class BakedClip:
    """Node transforms sampled at the key times (float64, before storage).

    Attributes
    ----------
    times : ndarray (T,)
    branch_t, branch_r : ndarray (B, T, 3), (B, T, 4)
        Each branch's translation and rotation in its parent's frame.
    leaf_t, leaf_r : ndarray (L, 3), (L, 4)
        Each leaf frame's static translation and rotation on its twig (the attachment).
    lamina_t, lamina_r : ndarray (L, T, 3), (L, T, 4)
        The leaves' local motion.
    leaf_scale : ndarray (L,)
    petiole_r, petiole_s : ndarray (L, T, 4), (L, T, 3)
    loop : bool
    """

    times: NDArray[np.float64]
    branch_t: NDArray[np.float64]
    branch_r: NDArray[np.float64]
    leaf_t: NDArray[np.float64]
    leaf_r: NDArray[np.float64]
    lamina_t: NDArray[np.float64]
    lamina_r: NDArray[np.float64]
    leaf_scale: NDArray[np.float64]
    petiole_r: NDArray[np.float64]
    petiole_s: NDArray[np.float64]
    loop: bool


def _quats(m: NDArray) -> NDArray[np.float64]:
    from leafwind.motion import quat_from_mat

    return quat_continuous(quat_from_mat(m))


def _nearest_rigid(m: NDArray) -> NDArray[np.float64]:
    """``m`` (..., 4, 4) with its 3x3 part replaced by the nearest rotation (polar part).

    A node's TRS cannot hold a shear; leafwind's frames are rigid, and this keeps the
    export valid (and as close as it can be) should one not be.
    """
    out = np.array(m, dtype=np.float64)
    r = out[..., :3, :3]
    # Rotations already (to rounding) are their own nearest: the SVD only for the others.
    off = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
    bad = ~((off <= 1e-13) & (np.linalg.det(r) > 0))
    if bad.any():
        u, _, vt = np.linalg.svd(r[bad])
        d = np.sign(np.linalg.det(u @ vt))
        u[..., :, 2] *= d[..., None]
        r[bad] = u @ vt
    return out


#: Node-keys computed at once (float64 temporaries of about 1 KB each): leaves are baked,
#: reduced and packed in chunks of ``_CHUNK_KEYS // keys`` leaves, branches in chunks of
#: ``_CHUNK_KEYS // branches`` keys, so the working set stays near 30 MB whatever the
#: scene; what grows with leaves × keys is the file's own bytes (56 per leaf-key).
_CHUNK_KEYS = 1 << 15


def _loop_flag(rig: Any, duration: float, loop: bool | None) -> bool:
    periods = loop_periods(rig)
    loops = _loops(duration, periods)
    if loop is None:
        return loops
    if loop and not loops:
        shown = ", ".join(f"{p:g}" for p in periods)
        raise ExportError(f"loop needs a duration that is a whole multiple of every noise "
                          f"channel's cycle ({shown} s; an anchored channel's is twice its "
                          f"period), got {duration:g}")
    return bool(loop)


def _close_loop(translations: tuple[NDArray, ...], rotations: tuple[NDArray, ...]) -> None:
    """Last key = first key, in place (channels on axis 0, keys on axis 1)."""
    for arr in translations:
        arr[:, -1] = arr[:, 0]
    for q in rotations:
        sign = np.where(np.sum(q[:, 0] * q[:, -2], -1) < 0, -1.0, 1.0)
        q[:, -1] = q[:, 0] * sign[:, None]


def branch_world(rig: Any, times: NDArray[np.float64]) -> NDArray | None:
    """The branch frames at ``times`` from the compiled kernels, ``(B, T, 12)`` (rows 0-2
    of each 4×4; what :func:`_bake_leaves` and :func:`_bake_branches` share), or None
    without them."""
    eng = rig._engine()
    return eng.branch_world(times) if eng.jit else None


def _bake_branches(rig: Any, times: NDArray[np.float64],
                   world: NDArray | None = None) -> tuple[NDArray, NDArray]:
    """Each branch's translation (B, T, 3) and rotation (B, T, 4) in its parent's frame.

    ``world``: :func:`branch_world` (compiled), composed by the compiled
    ``branch_locals`` kernel (``Rpᵀ·R``, ``Rpᵀ·(t − tp)``, the quaternions and their signs'
    continuity in one pass); else ``BranchSet.poses`` and the numpy reference
    (``mat_inverse_rigid``, ``quat_from_mat``), which the compiled path is tested against.
    """
    from leafwind.motion import mat_inverse_rigid, quat_from_mat
    from leafwind.motion._kernels import get_kernels

    n_b = len(rig.branches)
    kern = None if world is None else get_kernels()
    if kern is not None:
        t_out = np.empty((n_b, times.size, 3))
        r_out = np.empty((n_b, times.size, 4))
        kern["branch_locals"](np.ascontiguousarray(world, dtype=np.float64),
                              np.ascontiguousarray(rig.branches.parent, dtype=np.int64),
                              t_out, r_out)
        return t_out, r_out
    parent = rig.branches.parent
    has_parent = (parent >= 0)[:, None, None, None]
    up = np.maximum(parent, 0)
    t_out = np.empty((n_b, times.size, 3))
    r_out = np.empty((n_b, times.size, 4))
    step = max(1, _CHUNK_KEYS // max(1, n_b))
    for lo in range(0, times.size, step):
        sl = slice(lo, lo + step)
        if world is None:
            branch = rig.branches.poses(times[sl])                   # (B, t, 4, 4) world
        else:
            w = world[:, sl]
            branch = np.zeros((n_b, w.shape[1], 4, 4))
            branch[..., :3, :] = w.reshape(n_b, w.shape[1], 3, 4)
            branch[..., 3, 3] = 1.0
        pw = np.where(has_parent, branch[up], np.eye(4))
        blocal = mat_inverse_rigid(pw) @ branch
        t_out[:, sl] = blocal[..., :3, 3]
        r_out[:, sl] = quat_from_mat(blocal)
    return t_out, quat_continuous(r_out)


def _leaf_subset(leaves: Any, lo: int, hi: int) -> Any:
    """The leaves ``lo:hi`` of a LeafSet as a LeafSet of their own (same noise, same maths)."""
    from leafwind.motion import LeafSet

    sl = slice(lo, hi)
    drives = tuple(d.take(np.arange(lo, hi)) for d in leaves.drives)
    return LeafSet(wx=leaves.wx[sl], wy=leaves.wy[sl], wr=leaves.wr[sl], dx=leaves.dx[sl],
                   dy=leaves.dy[sl], a=leaves.a[sl], drives=drives)


def _local(scene: Any, times: NDArray[np.float64], lo: int, hi: int,
           jit: bool | None, branch: NDArray | None = None) -> NDArray[np.float64]:
    """``Poses.local`` of leaves ``lo:hi`` (n, T, 4, 4): from the compiled pose kernels
    (:meth:`~leafwind.motion.engine.WorldPoseEngine.poses_into`, the same pass as
    ``Scene.poses``) unless ``jit=False`` or numba is missing, else the numpy reference.
    ``branch``: the branch frames at ``times`` as :func:`branch_world` gives them (else
    computed here)."""
    rig = scene.rig
    eng = None if jit is False else rig._engine()
    if eng is not None and eng.jit:
        n, nt = hi - lo, times.size
        local = np.empty((n, nt, 4, 4))
        eng.poses_into(times, noise=np.empty((n, 3, nt)), angles=np.empty((n, nt, 3)),
                       displacement=np.empty((n, nt, 2)), local=local,
                       world=np.empty((n, nt, 4, 4)), leaves=(lo, hi), branch=branch)
        return local
    leaves = rig.leaves
    if lo != 0 or hi != len(leaves):
        leaves = _leaf_subset(leaves, lo, hi)
    return leaves.evaluate(times).local


def lamina_key(scene: Any, local: NDArray[np.float64], times: NDArray[np.float64], lo: int,
               hi: int) -> NDArray[np.float64]:
    """The lamina's transform in its leaf's frame: ``local · F`` with the rig's flutter
    (:mod:`leafwind.motion.flutter`), so that the node's world is ``Poses.world``; ``local``
    itself (the same array) without. ``local``: leaves ``lo:hi``, (n, T, 4, 4)."""
    rig = scene.rig
    if rig.flutter is None:
        return local
    out = local.copy()
    eng = rig._engine()
    if eng.jit:
        eng._apply_flutter(lo, hi, times, out, lo, 0, None, None)
        return out
    fl, _ = rig.flutter.evaluate(times)
    return out @ rig.flutter.mats(fl)[lo:hi]


def leaf_tracks(scene: Any, times: NDArray[np.float64], lo: int = 0,
                hi: int | None = None, *, jit: bool | None = None
                ) -> tuple[NDArray, NDArray, NDArray]:
    """The leaves' moving parts as matrices, for leaves ``lo:hi``.

    Returns
    -------
    local : ndarray of shape (n, T, 4, 4)
        The lamina's transform in the leaf's frame, unscaled: ``Poses.local``, times the
        flutter when the rig has one (:func:`lamina_key`).
    petiole : ndarray of shape (n, T, 4, 4)
        The straight petiole's rotation in the leaf frame (rigid, zero translation).
    petiole_scale : ndarray of shape (n, T, 3)
        Its scale ``(s, s, s · stretch)``: the petiole drawn is ``petiole ·
        diag(petiole_scale)`` applied to the shared petiole mesh.

    ``jit=False``: the numpy reference for the motion (else the compiled pose kernels).
    """
    from leafwind.motion import mat_petiole_straight

    hi = len(scene.rig.leaves) if hi is None else hi
    local = _local(scene, times, lo, hi, jit)                        # (n, T, 4, 4)
    scale = np.asarray(scene.leaf_scale, dtype=np.float64)[lo:hi]
    pl = float(scene.leaf_spec.petiole_length)
    # The petiole of a leaf of size s: in the unscaled frame the lamina's offset is
    # SX / s, SY / s; scaling back multiplies the petiole's columns by s.
    unscaled = local.copy()
    unscaled[..., :3, 3] /= scale[:, None, None]
    pet = mat_petiole_straight(unscaled, pl)
    del unscaled
    pet_len = np.linalg.norm(pet[..., :3, 2], axis=-1)               # stretch along z
    pet_s = np.stack([np.ones_like(pet_len), np.ones_like(pet_len), pet_len], -1)
    pet_s *= scale[:, None, None]
    pet[..., :3, 2] /= pet_len[..., None]
    return lamina_key(scene, local, times, lo, hi), pet, pet_s


def _bake_leaves(scene: Any, times: NDArray[np.float64], lo: int, hi: int,
                 loop: bool, *, jit: bool | None = None,
                 bend: bool = False) -> dict[str, NDArray]:
    """The animated tracks of leaves ``lo:hi``: ``lamina_t``, ``lamina_r``, ``petiole_r``,
    ``petiole_s``, each (n, T, k); with ``bend`` (the rig has flutter) also ``bend``
    (n, T, 2), the blade's (bend, curl) (:attr:`Poses.bend`).

    Compiled (the default with numba): one pass per leaf-key from the drives to the
    tracks (:meth:`~leafwind.motion.engine.WorldPoseEngine.lamina_tracks_into`: eqs.
    (9)-(13), the flutter, the matrix → translation / quaternion, the petiole and the
    quaternions' sign continuity; the leaves' tracks do not depend on the branches).
    ``jit=False``: the numpy reference (:func:`leaf_tracks`, ``quat_from_mat``,
    :func:`~leafwind.export.keyframes.quat_continuous`).
    """
    from leafwind.motion._kernels import get_kernels

    kern = None if jit is False else get_kernels()
    if kern is not None and scene.rig._engine().jit:
        # One compiled pass from the drives to the tracks (no (n, T, 4, 4) arrays, the
        # petiole once): the same bits as poses_into's local, then the leaf_tracks kernel
        # (petiole) and the flutter and leaf_tracks again (lamina), the route it replaced.
        n, nt = hi - lo, times.size
        tracks = {"lamina_t": np.empty((n, nt, 3)), "lamina_r": np.empty((n, nt, 4)),
                  "petiole_r": np.empty((n, nt, 4)), "petiole_s": np.empty((n, nt, 3))}
        if bend:
            tracks["bend"] = np.zeros((n, nt, 2))
        scale = np.ascontiguousarray(scene.leaf_scale, dtype=np.float64)
        scene.rig._engine().lamina_tracks_into(
            np.ascontiguousarray(times, dtype=np.float64), lo, hi, scale,
            float(scene.leaf_spec.petiole_length), tracks["lamina_t"], tracks["lamina_r"],
            tracks["petiole_r"], tracks["petiole_s"], tracks.get("bend"))
    else:
        local, pet, pet_s = leaf_tracks(scene, times, lo, hi, jit=jit)
        tracks = {"lamina_t": local[..., :3, 3].copy(), "lamina_r": _quats(local),
                  "petiole_r": _quats(pet), "petiole_s": pet_s}
        del local, pet
        if bend:
            fl = scene.rig.flutter
            tracks["bend"] = (np.zeros((hi - lo, times.size, 2)) if fl is None
                              else fl.take(np.arange(lo, hi)).evaluate(times)[1])
    if loop:
        _close_loop((tracks["lamina_t"], tracks["petiole_s"],
                     *([tracks["bend"]] if bend else [])),
                    (tracks["lamina_r"], tracks["petiole_r"]))
    return tracks


def bake(scene: Any, times: NDArray[np.float64], *, loop: bool | None = None) -> BakedClip:
    """Sample every node transform of ``scene`` at ``times`` (see the module docstring).

    All of it at once, (L, T, …) arrays: :func:`scene_packer` does the same in chunks.

    Parameters
    ----------
    scene : leafwind.scene.Scene
    times : ndarray of shape (T,)
        Strictly increasing, from 0.
    loop : bool, optional
        Make the last key equal the first. None: when the motion loops over
        ``times[-1]``; True when it does not raises :class:`ExportError`.
    """
    rig = scene.rig
    times = np.asarray(times, dtype=np.float64)
    loop = _loop_flag(rig, float(times[-1]), loop)
    branch_t, branch_r = _bake_branches(rig, times)
    if loop:
        _close_loop((branch_t,), (branch_r,))
    leaves = _bake_leaves(scene, times, 0, len(rig.leaves), loop)
    att = _nearest_rigid(rig.attachment)
    return BakedClip(
        times=times, branch_t=branch_t, branch_r=branch_r,
        leaf_t=att[:, :3, 3].copy(), leaf_r=_quats(att[:, None])[:, 0],
        lamina_t=leaves["lamina_t"], lamina_r=leaves["lamina_r"],
        leaf_scale=np.asarray(scene.leaf_scale, dtype=np.float64),
        petiole_r=leaves["petiole_r"], petiole_s=leaves["petiole_s"], loop=loop,
    )


def _reach(scene: Any, times: NDArray, leaf_scale: NDArray) -> tuple[NDArray, NDArray]:
    """Farthest carried point from each branch origin (B,) and each leaf origin (L,), m."""
    rig = scene.rig
    spec = scene.leaf_spec
    rest = rig.branches.poses(times[:1])[:, 0]                        # (B, 4, 4)
    origin = rest[:, :3, 3]
    leaf_extent = leaf_scale * (spec.petiole_length + float(spec.outline[:, 1].max()))
    leaf_pos = (rest[rig.branch_index] @ rig.attachment)[:, :3, 3]
    tips = origin + rig.branches.length[:, None] * rest[:, :3, 2]
    reach = np.zeros(len(rig.branches))
    parent = rig.branches.parent
    for pts, extra, anc in ((leaf_pos, leaf_extent, rig.branch_index.copy()),
                            (tips, np.zeros(len(tips)), np.arange(len(tips)))):
        while anc.size:
            d = np.linalg.norm(pts - origin[anc], axis=-1) + extra
            np.maximum.at(reach, anc, d)
            anc = parent[anc]
            keep = anc >= 0
            pts, extra, anc = pts[keep], extra[keep], anc[keep]
    return reach, leaf_extent




# --------------------------------------------------------------------------- texture
def _png(rgba: NDArray[np.uint8]) -> bytes:
    """PNG bytes, resampled to power-of-two sides (mipmaps everywhere, WebGL 1 included).

    The uvs span the image's [0, 1] square, so stretching it changes nothing on the leaf.
    """
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(rgba), "RGBA")
    pot = tuple(2 ** max(0, round(math.log2(n))) for n in im.size)
    if pot != im.size:
        im = im.resize(pot, Image.Resampling.LANCZOS)
    buf = io.BytesIO()
    im.save(buf, format="PNG")
    return buf.getvalue()


#: Each scene's leaf texture as PNG, by resolution (a scene's config is frozen and it reads
#: its photo once, so its texture never changes), dropped with the scene.
_TEXTURE_PNG: weakref.WeakKeyDictionary[Any, dict[int, bytes]] = weakref.WeakKeyDictionary()


def leaf_texture_beside(scene: Any, resolution: int) -> Callable[[], bytes]:
    """The scene's leaf texture PNG (:func:`_leaf_texture_png`) as a function to call when
    its bytes are needed: the procedural texture painted meanwhile in a daemon thread (a
    scene's first export: ~0.1 s at 512 px beside the bake; an interrupted export does not
    wait for it at exit), a ``leaf.texture`` file read now (so that a bad file fails the
    export before any work)."""
    from concurrent.futures import Future

    _ = scene.leaf_spec   # the scene's leaf made here, not raced for by the two threads
    if scene.config.leaf.texture or resolution in _TEXTURE_PNG.get(scene, {}):
        png = _leaf_texture_png(scene, resolution)
        return lambda: png
    done: Future[bytes] = Future()

    def paint() -> None:
        try:
            done.set_result(_leaf_texture_png(scene, resolution))
        except BaseException as exc:  # handed to the caller of result()
            done.set_exception(exc)

    threading.Thread(target=paint, name="leafwind-texture", daemon=True).start()
    return done.result


def _leaf_texture_png(scene: Any, resolution: int) -> bytes:
    """The texture an export embeds: painted and encoded once per scene and resolution;
    a ``leaf.texture`` file is read again each time (it may have changed on disk)."""
    # The scene owns where the texture comes from (leaf.texture, leaf.photo, procedural).
    if scene.config.leaf.texture:
        return _png(scene.leaf_texture("upper", resolution=resolution))
    cached = _TEXTURE_PNG.setdefault(scene, {})
    if resolution not in cached:
        cached[resolution] = _png(scene.leaf_texture("upper", resolution=resolution))
    return cached[resolution]
