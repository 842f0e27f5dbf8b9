"""Branches that sway, and the leaves they carry.

World pose of a leaf (column vectors, right to left)::

    world(t) = branch(t) · attachment · local(t)
    branch_b(t) = branch_parent(b)(t) · rest_b · R_Y(φY_b(t)) · R_X(φX_b(t))

A branch's frame has its origin at the branch's base and +Z along the branch (like the
petiole); ``rest_b`` places that base in the parent's frame, and the sway turns the
branch about its own base, so a child stays joined to its parent and a leaf's petiole base
(the attachment's origin) stays on its twig for all t. The sway angles are
``φ = A · N`` with bounded noise N, as for the leaves, from slower, smoother channels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind.errors import MotionError
from leafwind.motion.leaf import ChannelDrive, LeafMotion, LeafSet
from leafwind.motion.transforms import mat_inverse_rigid

__all__ = ["BranchSet", "Poses", "Rig"]


def _check_transforms(name: str, m: ArrayLike, n: int) -> NDArray[np.float64]:
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (n, 4, 4):
        raise MotionError(param=name, value=f"shape {a.shape}", allowed=f"of shape ({n}, 4, 4)")
    if not np.all(np.isfinite(a)):
        raise MotionError(param=name, allowed="finite")
    return a


class BranchSet:
    """``B`` branches in a tree (twig → branch → trunk, any depth).

    Parameters
    ----------
    parent : array_like of int, shape (B,)
        Index of each branch's parent, ``-1`` for a root; a parent comes before its
        children (``parent[b] < b``).
    rest_world : array_like of shape (B, 4, 4)
        Each branch's frame at rest, in world coordinates (origin at its base, +Z along
        it).
    length, thickness : array_like of shape (B,)
        Metres (thickness is the base diameter).
    amplitude : array_like of shape (B, 2)
        Sway amplitudes about the branch's X and Y, radians (0 for a static branch).
    drives : tuple of 2 ChannelDrive, optional
        Noise of the X and Y sway for the B branches; None when every amplitude is 0.
    """

    def __init__(self, parent: ArrayLike, rest_world: ArrayLike, length: ArrayLike,
                 thickness: ArrayLike, amplitude: ArrayLike | None = None,
                 drives: tuple[ChannelDrive, ChannelDrive] | None = None) -> None:
        p = np.asarray(parent)
        if p.ndim != 1 or not np.issubdtype(p.dtype, np.integer) or p.size == 0:
            raise MotionError(param="parent", value=f"{p.dtype} {p.shape}",
                              allowed="a non-empty 1-D int array")
        n = p.size
        if np.any(p >= np.arange(n)) or np.any(p < -1):
            bad = int(np.flatnonzero((p >= np.arange(n)) | (p < -1))[0])
            raise MotionError(param=f"parent[{bad}]", value=int(p[bad]),
                              allowed=f"-1 or an earlier branch (< {bad})")
        self.parent = p.astype(np.intp)
        self.rest_world = _check_transforms("rest_world", rest_world, n)
        self.length = np.broadcast_to(np.asarray(length, dtype=np.float64), (n,)).copy()
        self.thickness = np.broadcast_to(np.asarray(thickness, dtype=np.float64), (n,)).copy()
        amp = np.zeros((n, 2)) if amplitude is None else np.asarray(amplitude, dtype=np.float64)
        if amp.shape != (n, 2) or np.any(amp < 0) or not np.all(np.isfinite(amp)):
            raise MotionError(param="amplitude", allowed=f"finite, ≥ 0, of shape ({n}, 2)")
        if np.any(amp > 0) and (drives is None or len(drives) != 2
                                or any(len(d) != n for d in drives)):
            raise MotionError(param="drives", allowed=f"two ChannelDrive objects for {n} "
                              "branches (the branches sway)")
        self.amplitude = amp
        self.drives = drives
        # rest_b in the parent's frame (the parent's rest frame; world for roots).
        parent_rest = np.where((self.parent >= 0)[:, None, None],
                               self.rest_world[np.maximum(self.parent, 0)], np.eye(4))
        self.rest = mat_inverse_rigid(parent_rest) @ self.rest_world
        depth = np.zeros(n, dtype=np.intp)
        for b in range(n):
            if self.parent[b] >= 0:
                depth[b] = depth[self.parent[b]] + 1
        self._levels = [np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1)]

    def __len__(self) -> int:
        return int(self.parent.size)

    def sway_angles(self, times: ArrayLike) -> NDArray[np.float64]:
        """Sway angles (φX, φY) of every branch: ``(B, T, 2)``, ``|φ| ≤ amplitude``."""
        t = np.asarray(times, dtype=np.float64)
        out = np.zeros((len(self), t.size, 2))
        if self.drives is not None:
            for k in range(2):
                out[..., k] = self.amplitude[:, k, None] * self.drives[k](t)
        return out

    def poses(self, times: ArrayLike) -> NDArray[np.float64]:
        """World transforms of every branch frame at ``times``: ``(B, T, 4, 4)``."""
        from leafwind.motion.leaf import mat_leaf_local

        t = np.asarray(times, dtype=np.float64)
        phi = self.sway_angles(t)
        zeros = np.zeros((*phi.shape[:-1], 1))
        # R_Y(φY) · R_X(φX): the leaf kernel with no twist and no displacement.
        sway = mat_leaf_local(np.concatenate([phi, zeros], -1), np.zeros((*phi.shape[:-1], 2)))
        local = self.rest[:, None] @ sway
        out = np.empty_like(local)
        for level in self._levels:
            par = self.parent[level]
            roots = par < 0
            out[level[roots]] = local[level[roots]]
            kids = level[~roots]
            out[kids] = out[self.parent[kids]] @ local[kids]
        return out


@dataclass(frozen=True)
class Poses:
    """Poses of a rig at ``T`` times (every array is float64).

    Attributes
    ----------
    times : ndarray of shape (T,)
    branch : ndarray of shape (B, T, 4, 4)
        World transform of each branch frame.
    base : ndarray of shape (L, T, 4, 4)
        ``branch(t) · attachment``: each leaf's frame with no local motion (the twig
        frame a glTF leaf node hangs under). Its origin is the petiole base.
    local, noise, angles, displacement
        As in :class:`~leafwind.motion.leaf.LeafMotion`.
    world : ndarray of shape (L, T, 4, 4)
        ``base · local · F``: the lamina's world transform, flutter and all (``F`` = the
        identity when the rig has no flutter: then exactly ``base · local``).
    flutter : ndarray of shape (L, T, 2) or None
        Flutter angles (χ pitch about the lamina's X, ψ twist about the midrib), rad,
        that make ``F`` (:func:`leafwind.motion.flutter.mat_flutter`); None without
        flutter.
    bend : ndarray of shape (L, T, 2) or None
        The blade's (bend, curl), rad (:func:`leafwind.motion.bend_lamina`); None without.
    """

    times: NDArray[np.float64]
    branch: NDArray[np.float64]
    base: NDArray[np.float64]
    local: NDArray[np.float64]
    world: NDArray[np.float64]
    noise: NDArray[np.float64]
    angles: NDArray[np.float64]
    displacement: NDArray[np.float64]
    flutter: NDArray[np.float64] | None = None
    bend: NDArray[np.float64] | None = None


class Rig:
    """Branches + leaves: everything that moves in a scene.

    Parameters
    ----------
    branches : BranchSet
    leaves : LeafSet
        ``L`` leaves' motion.
    branch_index : array_like of int, shape (L,)
        The branch (twig) each leaf hangs on.
    attachment : array_like of shape (L, 4, 4)
        Each leaf's frame in its twig's frame (origin = petiole base on the twig); the
        wind's downwind lean is already in it.
    flutter : FlutterSet, optional
        Flutter and bend of the blades (:mod:`leafwind.motion.flutter`), on top of the
        local motion: ``world = branch · attachment · local · F``. None: rigid leaves.
    """

    def __init__(self, branches: BranchSet, leaves: LeafSet, branch_index: ArrayLike,
                 attachment: ArrayLike, flutter: Any = None) -> None:
        from leafwind.motion.flutter import FlutterSet

        self.branches = branches
        self.leaves = leaves
        if flutter is not None and (not isinstance(flutter, FlutterSet)
                                    or len(flutter) != len(leaves)):
            raise MotionError(param="flutter", value=type(flutter).__name__,
                              allowed=f"a FlutterSet of {len(leaves)} leaves, or None")
        self.flutter = flutter
        bi = np.asarray(branch_index)
        if bi.shape != (len(leaves),) or not np.issubdtype(bi.dtype, np.integer):
            raise MotionError(param="branch_index", value=f"{bi.dtype} {bi.shape}",
                              allowed=f"{len(leaves)} ints")
        if bi.size and (bi.min() < 0 or bi.max() >= len(branches)):
            bad = bi.min() if bi.min() < 0 else bi.max()
            raise MotionError(param="branch_index", value=int(bad),
                              allowed=f"in [0, {len(branches) - 1}]")
        self.branch_index = bi.astype(np.intp)
        self.attachment = _check_transforms("attachment", attachment, len(leaves))

    def motion(self, times: ArrayLike) -> LeafMotion:
        """The leaves' local motion alone (equations (9)-(13))."""
        return self.leaves.evaluate(times)

    def world(self, times: ArrayLike, *, out: NDArray | None = None,
              trig: str = "double") -> NDArray[np.float64]:
        """Only the leaves' world transforms ``(L, T, 4, 4)``: the per-frame pose update.

        The same numbers as ``self.poses(times).world`` to float rounding (``trig="single"``:
        float32 sin/cos, ~1e-7), computed by :class:`~leafwind.motion.engine.WorldPoseEngine`
        in cache-sized chunks; pass ``out`` to reuse one buffer frame after frame.
        """
        return self._engine(trig).world(times, out=out)

    def _engine(self, trig: str = "double") -> Any:
        from leafwind.motion.engine import WorldPoseEngine

        engines = self.__dict__.setdefault("_engines", {})
        if trig not in engines:
            engines[trig] = WorldPoseEngine(self, trig=trig)
        return engines[trig]

    def poses(self, times: ArrayLike, *, jit: bool | None = None) -> Poses:
        """Every transform at ``times`` (T,): see :class:`Poses`.

        With the compiled kernels (numba; the default unless ``LEAFWIND_NO_JIT`` is set)
        every array comes from one fused pass per leaf-frame
        (:meth:`~leafwind.motion.engine.WorldPoseEngine.poses_into`); ``jit=False``
        computes them with numpy from the definitions (:meth:`LeafSet.evaluate`,
        :meth:`BranchSet.poses`, matrix products), the reference the compiled path is
        tested equal to (1e-12).
        """
        t = np.asarray(times, dtype=np.float64)
        eng = None if jit is False else self._engine()
        if eng is None or not eng.jit:
            if jit:
                raise MotionError("jit=True needs numba (and LEAFWIND_NO_JIT unset)")
            return self._poses_numpy(t)
        n, nt = self.leaves.n, t.size
        arrays = {"noise": np.empty((n, 3, nt)), "angles": np.empty((n, nt, 3)),
                  "displacement": np.empty((n, nt, 2)), "local": np.empty((n, nt, 4, 4)),
                  "world": np.empty((n, nt, 4, 4)), "base": np.empty((n, nt, 4, 4))}
        if self.flutter is not None:
            arrays["flutter"] = np.empty((n, nt, 2))
            arrays["bend"] = np.empty((n, nt, 2))
        bw = eng.poses_into(t, **arrays)
        nb = len(self.branches)
        branch = np.empty((nb, nt, 4, 4))
        branch[:, :, :3, :] = bw.reshape(nb, nt, 3, 4)
        branch[:, :, 3, :3] = 0.0
        branch[:, :, 3, 3] = 1.0
        return Poses(times=t, branch=branch, **arrays)

    def _poses_numpy(self, times: ArrayLike) -> Poses:
        m = self.leaves.evaluate(times)
        branch = self.branches.poses(m.times)
        base = branch[self.branch_index] @ self.attachment[:, None]
        world = base @ m.local
        fl = bd = None
        if self.flutter is not None:
            fl, bd = self.flutter.evaluate(m.times)
            world = world @ self.flutter.mats(fl)
        return Poses(times=m.times, branch=branch, base=base, local=m.local, world=world,
                     noise=m.noise, angles=m.angles, displacement=m.displacement,
                     flutter=fl, bend=bd)

    def without_flutter(self) -> Rig:
        """The same rig with rigid leaves (the paper's model alone)."""
        return Rig(self.branches, self.leaves, self.branch_index, self.attachment)
