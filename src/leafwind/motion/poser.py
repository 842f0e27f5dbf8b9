"""Posing a few branches every frame: :class:`BranchPoser`."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind.motion.engine import KernelDrives

__all__ = ["BranchPoser"]


class BranchPoser:
    """World transforms of a :class:`~leafwind.motion.BranchSet`, one time at a time, fast:
    the renderer's per-frame pose of the structural branches that GPU motion leaves to
    the CPU, and any caller that poses a few dozen branches every frame.

    The same numbers as ``branches.poses([t])[:, 0]`` (to float rounding, 1e-12): through
    :mod:`leafwind.motion`'s compiled branch kernel where numba is there (a few
    microseconds for a few dozen branches, where numpy's per-call overhead makes
    :meth:`BranchSet.poses` ~0.35 ms), else (numba missing, ``LEAFWIND_NO_JIT=1``) by
    :meth:`BranchSet.poses` itself (faster here than the engine's numpy entry path).
    """

    def __init__(self, branches: Any) -> None:
        from leafwind.motion._kernels import get_kernels

        self.branches = branches
        nb = len(branches)
        kernels = get_kernels()
        self._kernel = None if kernels is None else kernels["branches"]
        self._last: tuple[float, NDArray[np.float64]] | None = None
        if self._kernel is None:
            return
        from leafwind.motion.packed import pack_rig

        pk = pack_rig(branches, dtype=np.float64)
        self._rest12 = np.ascontiguousarray(pk.branch_rest.reshape(nb, 12))
        self._parent = pk.branch_parent.astype(np.int64)
        # No sway (no drives): still reads, and the kernel composes the rest frames.
        self._drives = KernelDrives(pk, "twig", still=branches.drives is None)
        self._amp = np.ascontiguousarray(pk.branch_sway[:, :2].T)

    @property
    def jit(self) -> bool:
        """Whether the compiled kernel does the work."""
        return self._kernel is not None

    def __len__(self) -> int:
        return len(self.branches)

    def at(self, t: float) -> NDArray[np.float64]:
        """Every branch's world transform at time ``t``: ``(B, 4, 4)``. The same ``t``
        asked again (the shadow pass, a redraw) returns the same array."""
        t = float(t)
        if self._last is not None and self._last[0] == t:
            return self._last[1]
        times = np.array([t])
        if self._kernel is None:
            out = np.asarray(self.branches.poses(times)[:, 0], dtype=np.float64)
        else:
            nb = len(self.branches)
            out = np.empty((nb, 4, 4))
            out[:, 3, :] = (0.0, 0.0, 0.0, 1.0)
            bw = np.empty((nb, 1, 12))
            d = self._drives
            self._kernel(times, d.args, d.common(times), self._amp, self._rest12,
                         self._parent, bw)
            out[:, :3, :] = bw.reshape(nb, 3, 4)
        self._last = (t, out)
        return out
