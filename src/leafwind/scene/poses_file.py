"""The ``poses.npz`` file: the contract the renderer, the exporters and outside tools read.

Arrays (float64 unless said), L leaves, T times, B branches:

==============  ===============  ==================================================
name            shape            meaning
==============  ===============  ==================================================
times           (T,)             seconds
world           (L, T, 4, 4)     lamina world transform = branch · attachment · local · F
local           (L, T, 4, 4)     T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR)
flutter         (L, T, 2)        χ, ψ (rad): the flutter F about the lamina base (0: off)
bend            (L, T, 2)        bend, curl (rad) of the blade (0: off)
noise           (L, 3, T)        NX, NY, NR (|N| ≤ 1)
angles          (L, T, 3)        θX, θY, θR (rad), eqs. (9), (10), (13)
displacement    (L, T, 2)        SX, SY (m), eqs. (11), (12)
branch_world    (B, T, 4, 4)     every branch's frame at its base in world space
                                 (origin at the base, +Z along it); branch order as
                                 ``branch_parent``: trees in order, each tree's
                                 branches parents first, branch 0 the first trunk
==============  ===============  ==================================================

and the parameters used: ``WX WY WR DX DY a`` (L,), ``beta_x period_x phase_x`` (and _y,
_r) of the first bank channel, ``branch_index`` (L,) int, ``attachment`` (L, 4, 4),
``branch_parent`` (B,), ``leaf_scale`` (L,), ``seed``, ``fps`` and ``scene`` (the
validated scene as JSON text).

Every noise channel of the leaves' banks (each axis has a bank of K channels that the
leaves read at their own time offsets; rows are the axes X, Y, R, K the largest bank):

==============  ===============  ==================================================
bank_beta       (3, K)           β of channel j of each axis (NaN past its bank)
bank_period     (3, K)           period, seconds (NaN past its bank); an anchored
                                 channel repeats after twice it
bank_phase      (3, K)           the channel's own phase, seconds (NaN past its bank)
bank_rate       (3, K)           least samples per second of its table (NaN past it)
bank_seed       (3, K) int64     seed of the realisation (-1: none, or past its bank)
bank_anchored   (3, K) bool      anchored at rest at t + phase = 0, not looping
bank_size       (3,) int64       channels in each axis's bank
bank_index      (L, 3) int64     the channel leaf i reads on each axis
bank_offset     (L, 3)           leaf i's time offset on each axis, seconds: it reads
                                 channel ``bank_index`` at ``t + bank_offset + phase``
==============  ===============  ==================================================

``beta_x`` … ``phase_r`` equal ``bank_beta[:, 0]`` … ``bank_phase[:, 0]`` (kept for old
readers). The wind's gust and common channels mix in as
:class:`leafwind.motion.ChannelDrive` says.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from leafwind.errors import ConfigError

__all__ = ["POSES_ARRAYS", "poses_arrays", "stream_poses", "write_poses", "write_poses_streamed"]

POSES_ARRAYS = ("times", "world", "local", "noise", "angles", "displacement", "flutter", "bend")

#: Written beside them, in the same dtype: the branch frames (``Poses.branch``).
BRANCH_ARRAY = "branch_world"


#: Leaf-frames computed at once (a block of frames): bounds the working memory beside the
#: arrays of the file, which are filled block by block.
BLOCK_LEAF_FRAMES = 1 << 16

#: Leaf-frames of one call of the compiled pass in :func:`poses_arrays` (whole leaves,
#: written in place: no working memory, only the steps of ``progress``).
JIT_BLOCK_LEAF_FRAMES = 1 << 20


#: The ``dtype`` choices of the motion arrays (``world local noise angles displacement``).
POSES_DTYPES = ("float64", "float32")


def poses_arrays(scene: Any, times: np.ndarray | None = None, *,
                 progress: Callable[[int, int], None] | None = None,
                 dtype: str = "float64") -> dict[str, np.ndarray]:
    """The arrays of ``poses.npz`` for ``scene`` at ``times`` (default: every frame).

    The arrays are allocated once and filled a block at a time, so the peak is the file's
    arrays (352 bytes per leaf-frame, 176 in float32) plus a bounded block: the compiled
    pass writes straight into them, a block of whole leaves at a time
    (:data:`JIT_BLOCK_LEAF_FRAMES` leaf-frames; each block one contiguous run of every
    array), the numpy path a block of frames (:data:`BLOCK_LEAF_FRAMES`).
    ``progress(done, total)`` is called after each block with the leaf-frames done.

    ``branch_world`` (B, T, 4, 4) is :attr:`Poses.branch <leafwind.motion.Poses>`, in
    ``dtype`` too.

    ``dtype="float32"`` stores the seven motion arrays in float32: each value is the
    float64 one rounded to the nearest float32 (relative error ≤ 2⁻²⁴ ≈ 6e-8, docs/poses.md);
    ``times`` and the parameters stay as they are.
    """
    from leafwind._validate import check_choice

    check_choice("dtype", dtype, POSES_DTYPES, error=ConfigError)
    dt = np.dtype(dtype)
    t = scene.times() if times is None else np.asarray(times, dtype=np.float64)
    n_l = scene.n_leaves
    out = {
        "times": t,
        "world": np.empty((n_l, t.size, 4, 4), dt),
        "local": np.empty((n_l, t.size, 4, 4), dt),
        "noise": np.empty((n_l, 3, t.size), dt),
        "angles": np.empty((n_l, t.size, 3), dt),
        "displacement": np.empty((n_l, t.size, 2), dt),
        "flutter": np.zeros((n_l, t.size, 2), dt),
        "bend": np.zeros((n_l, t.size, 2), dt),
    }
    n_b = len(scene.rig.branches)
    bw_out = out[BRANCH_ARRAY] = np.zeros((n_b, t.size, 4, 4), dt)
    bw_out[..., 3, 3] = 1.0
    if scene.rig.flutter is None:  # rigid leaves: zeros, the arrays kept for every reader
        keys = POSES_ARRAYS[1:6]
    else:
        keys = POSES_ARRAYS[1:]
    eng = scene.rig._engine()
    if eng.jit:  # straight into the file's arrays, no block copies
        bw = eng.branch_world(t)
        bw_out[..., :3, :] = bw.reshape(n_b, t.size, 3, 4)
        rows = max(1, JIT_BLOCK_LEAF_FRAMES // max(1, t.size))
        for lo in range(0, n_l, rows):
            hi = min(n_l, lo + rows)
            eng.poses_into(t, branch=bw, leaves=(lo, hi), **{k: out[k][lo:hi] for k in keys})
            if progress is not None:
                progress(hi * t.size, n_l * t.size)
        out.update(scene.parameters())
        return out
    step = max(1, BLOCK_LEAF_FRAMES // max(1, n_l))
    for lo in range(0, t.size, step):
        sl = slice(lo, min(t.size, lo + step))
        p = scene.poses(t[sl])
        bw_out[:, sl] = p.branch
        out["world"][:, sl] = p.world
        out["local"][:, sl] = p.local
        out["noise"][:, :, sl] = p.noise
        out["angles"][:, sl] = p.angles
        out["displacement"][:, sl] = p.displacement
        if p.flutter is not None:
            out["flutter"][:, sl] = p.flutter
            out["bend"][:, sl] = p.bend
        del p
        if progress is not None:
            progress(sl.stop * n_l, t.size * n_l)
    out.update(scene.parameters())
    return out


def write_poses(path: str | os.PathLike[str], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` as an ``.npz`` atomically (nothing is left on failure), streamed
    into the file: no copy of the archive is made in memory."""
    from leafwind.export.arrays import write_npz

    p = Path(path)
    if p.suffix.lower() != ".npz":
        raise ConfigError(param="output", value=str(path), allowed="a .npz file")
    if p.is_dir():
        raise ConfigError(param="output", value=str(path), allowed="a file, not a directory")
    return write_npz(p, arrays)


#: Leaf-frames of one tile of :func:`stream_poses` (a chunk of leaves × a block of frames):
#: its arrays, ~352 bytes a leaf-frame in float64, are the working memory, whatever the
#: file's size.
STREAM_LEAF_FRAMES = 1 << 17


def _member_shapes(n_l: int, n_t: int, n_b: int) -> dict[str, tuple[tuple[int, ...], int]]:
    """Each streamed array's shape and the axis of its frames."""
    return {"world": ((n_l, n_t, 4, 4), 1), "local": ((n_l, n_t, 4, 4), 1),
            "noise": ((n_l, 3, n_t), 2), "angles": ((n_l, n_t, 3), 1),
            "displacement": ((n_l, n_t, 2), 1), "flutter": ((n_l, n_t, 2), 1),
            "bend": ((n_l, n_t, 2), 1), BRANCH_ARRAY: ((n_b, n_t, 4, 4), 1)}


def _npy_header(shape: tuple[int, ...], dt: np.dtype) -> bytes:
    """The header :func:`numpy.save` writes for a C-ordered array of ``shape`` and ``dt``."""
    import io

    from numpy.lib import format as npy_format

    buf = io.BytesIO()
    npy_format.write_array_header_1_0(
        buf, {"descr": npy_format.dtype_to_descr(dt), "fortran_order": False, "shape": shape})
    return buf.getvalue()


def _write_tile(fh: Any, header: int, shape: tuple[int, ...], axis: int, block: np.ndarray,
                row0: int, f0: int) -> None:
    """Write ``block`` (rows ``row0 :``, frames ``f0 :`` of an array of ``shape`` whose
    frames are on ``axis``) at its place in the raw ``.npy`` file ``fh``."""
    block = np.ascontiguousarray(block)
    n_t = shape[axis]
    tail = int(np.prod(shape[axis + 1:], dtype=np.int64)) * block.itemsize
    mid = int(np.prod(shape[1:axis], dtype=np.int64))
    row = mid * n_t * tail
    if block.shape[axis] == n_t:  # whole rows: one piece
        fh.seek(header + row0 * row)
        fh.write(memoryview(block).cast("B"))
        return
    nf = block.shape[axis]
    flat = block.reshape(block.shape[0] * mid, nf * tail // block.itemsize)
    for k in range(flat.shape[0]):
        fh.seek(header + (row0 * mid + k) * n_t * tail + f0 * tail)
        fh.write(memoryview(flat[k]).cast("B"))


def stream_poses(scene: Any, path: str | os.PathLike[str], times: np.ndarray | None = None,
                 *, progress: Callable[[int, int], None] | None = None,
                 dtype: str = "float64", head: int = 0,
                 tile: int = STREAM_LEAF_FRAMES) -> dict[str, np.ndarray]:
    """Write ``poses.npz`` for ``scene`` into the file ``path`` (not atomically: see
    :func:`write_poses_streamed`), a tile of leaves × frames at a time.

    The same arrays as :func:`poses_arrays` (equal, value for value, in the same order
    and compression as ``numpy.savez_compressed``), but the peak memory is a tile
    (at most ``tile`` leaf-frames and ``tile`` branch-frames; at least one leaf-frame) and
    the scene's parameters, not the file: each array is written as raw ``.npy`` into a
    scratch folder beside ``path`` (tile by tile, at its place), then deflated into its
    zip member (ZIP64 past 4 GiB).
    The scratch folder needs the arrays' uncompressed size on that disk while it lasts;
    it is removed on success and on any failure.

    Returns ``times`` and the first ``head`` leaves' ``world`` and ``local`` (for the
    trajectory plot); ``progress(done, total)`` gets leaf-frames done.
    """
    import shutil
    import tempfile
    import zipfile

    from leafwind._validate import check_choice

    check_choice("dtype", dtype, POSES_DTYPES, error=ConfigError)
    dt = np.dtype(dtype)
    t = scene.times() if times is None else np.asarray(times, dtype=np.float64)
    n_l, n_t = scene.n_leaves, t.size
    n_b = len(scene.rig.branches)
    shapes = _member_shapes(n_l, n_t, n_b)
    keys = POSES_ARRAYS[1:6] if scene.rig.flutter is None else POSES_ARRAYS[1:]
    eng = scene.rig._engine()
    # Tiles: frames outer, leaves inner; whole rows of frames when one leaf's fit.
    # (every branch's frames are computed once per block of frames: at most a tile of them)
    nf = max(1, min(n_t, tile // max(1, n_b)))
    nl = max(1, tile // nf) if eng.jit else n_l  # the numpy path computes every leaf
    if not eng.jit:
        nf = max(1, min(n_t, tile // max(1, n_l, n_b)))
    target = Path(path)
    scratch = sum(int(np.prod(shape, dtype=np.int64)) for shape, _ in shapes.values())
    scratch *= dt.itemsize
    free = shutil.disk_usage(target.parent).free
    if scratch > free:
        from leafwind.errors import ExportError

        raise ExportError(f"cannot write {str(target)!r}: its arrays need {scratch:,} bytes "
                          f"of scratch space beside it, {free:,} are free",
                          param="output", value=str(target),
                          allowed=f"a folder with {scratch:,} bytes free")
    head_out: dict[str, np.ndarray] = {"times": t}
    with tempfile.TemporaryDirectory(prefix=".leafwind-poses-", dir=target.parent) as tmp:
        files: dict[str, Any] = {}
        try:
            for k in shapes:
                files[k] = open(Path(tmp) / f"{k}.npy", "w+b")
            headers = {}
            for k, (shape, _) in shapes.items():
                h = _npy_header(shape, dt)
                headers[k] = len(h)
                files[k].write(h)
                # sized now (sparse): arrays not computed (rigid flutter, bend) read zeros
                files[k].truncate(len(h) + int(np.prod(shape, dtype=np.int64)) * dt.itemsize)
            done = 0
            for f0 in range(0, n_t, nf):
                f1 = min(n_t, f0 + nf)
                ts = t[f0:f1]
                # A block of frames' branch frames, once for all its tiles of leaves.
                bw_block = eng.branch_world(ts) if eng.jit else None
                for lo in range(0, max(n_l, 1), nl):
                    hi = min(n_l, lo + nl)
                    if eng.jit:
                        buf = {k: np.empty((hi - lo, 3, f1 - f0) if k == "noise"
                                           else (hi - lo, f1 - f0, *shapes[k][0][2:]), dt)
                               for k in keys}
                        if hi > lo:
                            eng.poses_into(ts, branch=bw_block, leaves=(lo, hi), **buf)
                        bw = bw_block.reshape(n_b, -1, 3, 4)
                    else:
                        p = scene.poses(ts)
                        buf = {"world": p.world, "local": p.local, "noise": p.noise,
                               "angles": p.angles, "displacement": p.displacement}
                        if p.flutter is not None:
                            buf.update(flutter=p.flutter, bend=p.bend)
                        buf = {k: v.astype(dt, copy=False) for k, v in buf.items()}
                        bw = p.branch[:, :, :3, :]
                    for k, v in buf.items():
                        _write_tile(files[k], headers[k], shapes[k][0], shapes[k][1], v,
                                    lo, f0)
                    if lo == 0:  # the branch frames, once
                        full = np.zeros((n_b, f1 - f0, 4, 4), dt)
                        full[..., :3, :] = bw
                        full[..., 3, 3] = 1.0
                        _write_tile(files[BRANCH_ARRAY], headers[BRANCH_ARRAY],
                                    shapes[BRANCH_ARRAY][0], 1, full, 0, f0)
                    del buf, bw
                    done += (hi - lo) * (f1 - f0)
                    if progress is not None:
                        progress(done, n_l * n_t)
            arrays: dict[str, Any] = {"times": t, **{k: files[k] for k in shapes}}
            arrays.update(scene.parameters())
            with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED,
                                 allowZip64=True) as zf:
                for name, val in arrays.items():
                    with zf.open(name + ".npy", "w", force_zip64=True) as member:
                        if isinstance(val, np.ndarray):
                            from numpy.lib import format as npy_format

                            npy_format.write_array(member, np.asanyarray(val),
                                                   allow_pickle=False)
                        else:
                            val.seek(0)
                            shutil.copyfileobj(val, member, 1 << 20)
            if head:
                for k in ("world", "local"):
                    m = np.load(Path(tmp) / f"{k}.npy", mmap_mode="r")
                    head_out[k] = np.array(m[:head])
                    del m
        finally:
            for fh in files.values():
                fh.close()
    return head_out


def write_poses_streamed(path: str | os.PathLike[str], scene: Any,
                         times: np.ndarray | None = None, *,
                         dtype: str = "float64") -> Path:
    """:func:`stream_poses` into ``path``, atomically (nothing is left on failure)."""
    from leafwind._io import atomic_path

    p = Path(path)
    if p.suffix.lower() != ".npz":
        raise ConfigError(param="output", value=str(path), allowed="a .npz file")
    if p.is_dir():
        raise ConfigError(param="output", value=str(path), allowed="a file, not a directory")
    with atomic_path(p) as tmp:
        stream_poses(scene, tmp, times, dtype=dtype)
    return p
