"""The structural branches' poses per frame, through motion's compiled branch kernel.

With GPU motion the renderer poses its structural (not leaf-bearing) branches on the CPU
each frame with :meth:`leafwind.motion.BranchSet.poses`: a few dozen branches, but numpy's
per-call overhead makes it ~0.5 ms a frame. :class:`FastBranchPoses` answers the same
``poses(times)`` with :meth:`leafwind.motion.engine.WorldPoseEngine.branch_world` (numba),
the same numbers to float rounding, in a few microseconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FastBranchPoses", "speed_up_renderer"]


class FastBranchPoses:
    """``poses(times)`` of a :class:`~leafwind.motion.BranchSet` from the compiled kernel.

    The engine wants a rig: the branches carry one stand-in leaf (leaf 0's drives of the
    scene, on branch 0), which :meth:`poses` never evaluates.
    """

    def __init__(self, branches: Any, engine: Any) -> None:
        self.branches = branches
        self.engine = engine
        self._last: tuple[float, NDArray] | None = None

    @classmethod
    def build(cls, branches: Any, leaf_drives: tuple) -> FastBranchPoses | None:
        """None where the compiled kernels are not there (numba missing, LEAFWIND_NO_JIT)."""
        from leafwind.motion import ChannelDrive, LeafSet, Rig
        from leafwind.motion.engine import WorldPoseEngine

        drives = tuple(ChannelDrive(d.bank, d.index[:1], d.offset[:1], gust=d.gust,
                                    gust_weight=d.gust_weight, delay=d.delay[:1],
                                    common=d.common, common_weight=d.common_weight)
                       for d in leaf_drives)
        leaves = LeafSet(wx=0.0, wy=0.0, wr=0.0, dx=0.0, dy=0.0, a=0.0, drives=drives)
        rig = Rig(branches, leaves, np.zeros(1, dtype=np.intp), np.eye(4)[None])
        engine = WorldPoseEngine(rig, threads=1)
        return cls(branches, engine) if engine.jit else None

    def __len__(self) -> int:
        return len(self.branches)

    def poses(self, times: ArrayLike) -> NDArray[np.float64]:
        """World transforms of every branch frame at ``times``: ``(B, T, 4, 4)``."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if t.size == 1 and self._last is not None and self._last[0] == float(t[0]):
            return self._last[1]  # the same frame asked again (draw after update)
        bw = self.engine.branch_world(t)  # (B, T, 12)
        out = np.empty((*bw.shape[:2], 4, 4))
        out[..., :3, :] = bw.reshape(*bw.shape[:2], 3, 4)
        out[..., 3, :] = (0.0, 0.0, 0.0, 1.0)
        if t.size == 1:
            self._last = (float(t[0]), out)
        return out


def speed_up_renderer(renderer: Any, scene: Any) -> bool:
    """Swap the renderer's structural-branch poser for :class:`FastBranchPoses`.

    Returns whether it did (GPU motion with structural branches and numba present).
    The renderer's own ``BranchSet`` stays the reference; this is only a faster path to
    the same poses (render/ should adopt it, then this goes).
    """
    from leafwind.motion import BranchSet

    bs = getattr(renderer, "_struct_set", None)
    if getattr(renderer, "motion", None) != "gpu" or not isinstance(bs, BranchSet):
        return False
    fast = FastBranchPoses.build(bs, scene.rig.leaves.drives)
    if fast is None:
        return False
    renderer._struct_set = fast
    return True
