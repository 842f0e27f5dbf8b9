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

__all__ = ["POSES_ARRAYS", "poses_arrays", "write_poses"]

POSES_ARRAYS = ("times", "world", "local", "noise", "angles", "displacement", "flutter", "bend")

#: Written beside them, in the same dtype: the branch frames (``Poses.branch``).
BRANCH_ARRAY = "branch_world"


#: Leaf-frames computed at once (a block of frames): bounds the working memory beside the
#: arrays of the file, which are filled block by block.
BLOCK_LEAF_FRAMES = 1 << 16


#: The ``dtype`` choices of the motion arrays (``world local noise angles displacement``).
POSES_DTYPES = ("float64", "float32")


def poses_arrays(scene: Any, times: np.ndarray | None = None, *,
                 progress: Callable[[int, int], None] | None = None,
                 dtype: str = "float64") -> dict[str, np.ndarray]:
    """The arrays of ``poses.npz`` for ``scene`` at ``times`` (default: every frame).

    The arrays are allocated once and filled a block of frames at a time
    (:data:`BLOCK_LEAF_FRAMES` leaf-frames), so the peak is the file's arrays (352 bytes
    per leaf-frame, 176 in float32) plus a bounded block; ``progress(done, total)`` is
    called after each block with the frames done.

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
    step = max(1, BLOCK_LEAF_FRAMES // max(1, n_l))
    eng = scene.rig._engine()
    for lo in range(0, t.size, step):
        sl = slice(lo, min(t.size, lo + step))
        if eng.jit:  # straight into the file's arrays, no block copies
            bw = eng.poses_into(t[sl], frame0=lo, **{k: out[k] for k in keys})
            bw_out[:, sl, :3, :] = bw.reshape(n_b, -1, 3, 4)
        else:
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
            progress(sl.stop, t.size)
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
