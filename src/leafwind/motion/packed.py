"""A rig's motion as flat arrays: what a GPU (or any engine) needs to evaluate it.

:func:`pack_rig` turns a :class:`leafwind.motion.Rig` (or a scene) into a
:class:`PackedRig` of named numpy arrays, with no OpenGL: the native renderer's pose pass
uploads them as they are, and the web export embeds them. The channel rows index one
table of every distinct noise channel the rig reads (leaf, branch and flutter drives,
their common channels and gust lattices), in a fixed order: same rig, same arrays.

:``pack_rig(..., dtype=np.float64)`` is the same packing without float32's rounding: what
the compiled CPU engine (:mod:`leafwind.motion.engine`) builds its kernel inputs from, so
that every consumer of the motion reads one packing.

:func:`packed_drive` evaluates a drive from the arrays alone, the way the GLSL ``drive()``
does (``glsl/drive.glsl``), in float64: the reference a port of the shaders is checked
against, and itself checked against :meth:`leafwind.motion.ChannelDrive.__call__`.

References
----------
Ota et al., "1/f^β noise-based real-time animation of trees swaying in wind fields",
eqs. (9)-(13): the leaves' motion these arrays drive.
Fritsch & Carlson (1980), "Monotone piecewise cubic interpolation": the slopes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind.errors import MotionError

__all__ = ["PackedRig", "noise_channels", "pack_rig", "packed_channel", "packed_drive"]

F32 = np.float32


def noise_channels(rig: Any) -> list[Any]:
    """Every distinct noise channel that drives ``rig``, in :class:`PackedRig` row order:
    leaf drives, then branch drives, then flutter drives; per drive its bank, its common
    channel, its gust lattice. ``rig`` may be a :class:`~leafwind.motion.BranchSet`
    (branch drives only)."""
    seen: set[int] = set()
    chans: list[Any] = []
    flutter = rig.flutter.drives if getattr(rig, "flutter", None) is not None else ()
    leaves = rig.leaves.drives if hasattr(rig, "leaves") else ()
    branches = rig.branches if hasattr(rig, "branches") else rig
    for d in list(leaves) + list(branches.drives or ()) + list(flutter):
        for ch in (*d.bank, d.common, *d.gust_lattice):
            if ch is not None and id(ch) not in seen:
                seen.add(id(ch))
                chans.append(ch)
    return chans


def lattice_first_row(drive: Any, rows: dict[int, int]) -> int | None:
    """The first row of ``drive``'s gust lattice when its channels are consecutive rows
    (node k at that row + k, as the shader reads them), else None."""
    lat = drive.gust_lattice
    first = rows.get(id(lat[0])) if lat else None
    if first is None or any(rows.get(id(ch)) != first + k for k, ch in enumerate(lat)):
        return None
    return first


@dataclass(frozen=True, eq=False)
class PackedRig:
    """A rig's motion parameters as arrays (L leaves, B branches, C noise channels of at
    most W samples). Rows of channels are float32 (exact up to 2^24 channels).

    Every float array below is float32 (what the GPU reads), or float64 in the form
    ``pack_rig(..., dtype=np.float64)`` makes (:attr:`dtype`): the same values unrounded,
    which the CPU engine reads.

    Attributes
    ----------
    noise : ndarray (C, W, 2) float32
        Per channel row, its table (``[..., 0]``) and Fritsch-Carlson slopes
        (``[..., 1]``, :func:`leafwind.noise.loop_slopes`), zero past its size.
    chan_info : ndarray (C, 4) float32
        Per channel: (size S, cycle in s, phase in s, 0). Sample position of time t:
        ``((t + phase) * S / cycle) mod S``.
    leaf_mix, twig_mix : ndarray (5, 3) and (5, 2) float32
        The leaves' drives (x, y, r) and the branches' (x, y), one column per axis, rows:
        common channel row (-1: none), common weight, first gust-lattice row (-1: none),
        gust weight, lattice nodes (≥ 1). A branch-less-drive rig has no mix (-1, 0, -1,
        0, 1).
    leaf_attachment : ndarray (L, 3, 4) float32
        Top three rows of each leaf's attachment matrix in its twig's frame.
    leaf_amp : ndarray (L, 4) float32
        (wx, wy, wr, a): eqs. (9), (10), (13).
    leaf_disp : ndarray (L, 4) float32
        (dx, dy, scale, twig): eqs. (11), (12), the leaf's scale, and its twig's place in
        :attr:`twig_index` (its row in the twig pass).
    leaf_chan : ndarray (L, 4) float32
        Channel rows of the x, y, r drives; the petiole length (mesh units).
    leaf_offset : ndarray (L, 4) float32
        Time offsets of the x, y, r drives (s); the gust delay (s).
    leaf_gust : ndarray (L, 2) float32
        Place in the gust field: lattice node, fraction to the next.
    flutter_chan, flutter_offset, flutter_amp : ndarray (L, 4) float32 or None
        With flutter (:mod:`leafwind.motion.flutter`): rows of the pitch, twist and curl
        channels and the pivot (lamina base, m); their offsets (and 0); amplitudes
        (pitch P, twist Q, bend B, curl C). None without.
    flutter_lag, flutter_step : float
        The blade's bend lag and the flutter band's step (s); 0 without flutter.
    branch_rest : ndarray (B, 3, 4) float32
        Top three rows of each branch's rest matrix in its parent's frame.
    branch_sway : ndarray (B, 4) float32
        (amplitude x, amplitude y, channel row x, channel row y).
    branch_offset : ndarray (B, 4) float32
        Time offsets x, y; gust delays x, y.
    branch_gust : ndarray (B, 2) float32
        Place in the gust field: lattice node, fraction.
    branch_size : ndarray (B, 4) float32
        Base radius, length, top/base radius ratio; the parent's row in the structural
        set (-1: the root, or none).
    branch_parent : ndarray (B,) int32
        Parent branch (-1 for a root).
    structural : ndarray (B,) bool
        True for a branch no leaf hangs on (posed apart, on the CPU, in the renderer).
    twig_index : ndarray (T,) int64
        The leaf-bearing branches, in the twig pass's order.
    struct_index : ndarray (S,) int64
        The structural branches, in their set's order.
    """

    noise: NDArray[np.float32]
    chan_info: NDArray[np.float32]
    leaf_mix: NDArray[np.float32]
    twig_mix: NDArray[np.float32]
    leaf_attachment: NDArray[np.float32]
    leaf_amp: NDArray[np.float32]
    leaf_disp: NDArray[np.float32]
    leaf_chan: NDArray[np.float32]
    leaf_offset: NDArray[np.float32]
    leaf_gust: NDArray[np.float32]
    flutter_chan: NDArray[np.float32] | None
    flutter_offset: NDArray[np.float32] | None
    flutter_amp: NDArray[np.float32] | None
    flutter_lag: float
    flutter_step: float
    branch_rest: NDArray[np.float32]
    branch_sway: NDArray[np.float32]
    branch_offset: NDArray[np.float32]
    branch_gust: NDArray[np.float32]
    branch_size: NDArray[np.float32]
    branch_parent: NDArray[np.int32]
    structural: NDArray[np.bool_]
    twig_index: NDArray[np.int64]
    struct_index: NDArray[np.int64]

    def __post_init__(self) -> None:
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def dtype(self) -> np.dtype:
        """float32 (the GPU's form) or float64 (the CPU engine's)."""
        return self.noise.dtype

    @property
    def n_leaves(self) -> int:
        return int(self.leaf_amp.shape[0])

    @property
    def n_branches(self) -> int:
        return int(self.branch_sway.shape[0])

    def leaf_records(self) -> NDArray[np.float32]:
        """Per leaf, the pose pass's vertex record ``(L, 30)`` or with flutter ``(L, 42)``:
        attachment rows, amp, disp, chan, offset, gust (then flutter chan, offset, amp)."""
        cols = [self.leaf_attachment.reshape(-1, 12), self.leaf_amp, self.leaf_disp,
                self.leaf_chan, self.leaf_offset, self.leaf_gust]
        if self.flutter_chan is not None:
            cols += [self.flutter_chan, self.flutter_offset, self.flutter_amp]
        return np.ascontiguousarray(np.concatenate(cols, axis=1), dtype=F32)

    def cubic_coeffs(self) -> NDArray[np.float64]:
        """Per channel row and sample, the power-basis coefficients of the channel's
        monotone cubic on the segment that starts there: ``(C, W, 4)`` float64, zero past
        the channel's size (:func:`leafwind.noise.interp.loop_cubic_coeffs` of the packed
        table and slopes; of the float64 form, exactly the channels' own)."""
        from leafwind.noise.interp import loop_cubic_coeffs

        out = np.zeros((*self.noise.shape[:2], 4))
        for c in range(self.noise.shape[0]):
            s = round(float(self.chan_info[c, 0]))
            tab = self.noise[c, :s].astype(np.float64)
            out[c, :s] = loop_cubic_coeffs(tab[:, 0], slopes=tab[:, 1])
        return out

    def twig_records(self) -> NDArray[np.float32]:
        """Per leaf-bearing branch (:attr:`twig_index`), the twig pass's record ``(T, 26)``:
        rest rows, sway, offsets, size (parent in the structural set), gust."""
        i = self.twig_index
        return np.ascontiguousarray(np.concatenate(
            [self.branch_rest[i].reshape(-1, 12), self.branch_sway[i], self.branch_offset[i],
             self.branch_size[i], self.branch_gust[i]], axis=1), dtype=F32)

    def struct_records(self) -> NDArray[np.float32]:
        """Per structural branch (:attr:`struct_index`), the structural pass's record
        ``(S, 8, 4)`` (8 RGBA texels): rest rows, sway, offsets, (gust node, fraction,
        parent's row in the structural set or -1, 0), then two texels the web page's live
        wind fills (zeros here)."""
        i = self.struct_index
        out = np.zeros((i.size, 8, 4), dtype=F32)
        out[:, 0:3] = self.branch_rest[i]
        out[:, 3] = self.branch_sway[i]
        out[:, 4] = self.branch_offset[i]
        out[:, 5, 0:2] = self.branch_gust[i]
        out[:, 5, 2] = self.branch_size[i, 3]
        return out


def _mix(drives: Any, rows: dict[int, int], naxes: int, dt: np.dtype,
         part: str) -> NDArray[np.floating]:
    out = np.array([[-1.0], [0.0], [-1.0], [0.0], [1.0]]).repeat(naxes, 1)
    for k, d in enumerate(drives or ()):
        first = lattice_first_row(d, rows) if d.gust_weight > 0 else None
        if d.gust_weight > 0 and first is None:
            raise MotionError(f"pack_rig: the {part} drive {k}'s gust lattice is not "
                              "consecutive channels")
        out[:, k] = (float(rows.get(id(d.common), -1)), float(d.common_weight),
                     -1.0 if first is None else float(first), float(d.gust_weight),
                     float(max(1, len(d.gust_lattice))))
    return out.astype(dt)


def _gust_drive(drives: Any, part: str, *, same_delay: bool) -> Any:
    """The drive whose place in the gust field (node, fraction; and delay if
    ``same_delay``) the packing stores once for every axis; checked to be every gusty
    axis's."""
    gusty = [d for d in drives if d.gust_weight > 0]
    ref = gusty[0] if gusty else drives[0]
    for d in gusty[1:]:
        if not (np.array_equal(d.gust_node, ref.gust_node)
                and np.array_equal(d.gust_frac, ref.gust_frac)
                and (not same_delay or np.array_equal(d.delay, ref.delay))):
            raise MotionError(f"pack_rig: the {part} drives' axes sit at different places "
                              "in the gust field (node, fraction or delay)")
    return ref


def _rows_of(drive: Any, rows: dict[int, int]) -> NDArray[np.float64]:
    bank = np.array([rows[id(c)] for c in drive.bank], dtype=np.float64)
    return bank[drive.index]


def pack_rig(source: Any, *, leaf_scale: Any = None, petiole_length: float | None = None,
             top_ratio: float | None = None, dtype: Any = np.float32) -> PackedRig:
    """Pack a rig's motion into arrays.

    Parameters
    ----------
    source : leafwind.scene.Scene, leafwind.motion.Rig or leafwind.motion.BranchSet
        A scene gives its rig, its leaves' scale and its leaf's petiole length; a branch
        set alone packs no leaves (L = 0).
    leaf_scale : float or array_like of shape (L,), optional
        Overrides the scene's (a bare rig: 1).
    petiole_length : float, optional
        Overrides the scene's (a bare rig: 0).
    top_ratio : float or array_like of shape (B,), optional
        The branch tubes' top/base radius ratio; overrides the scene layout's (a bare
        rig: 1).
    dtype : {float32, float64}
        Of the float arrays: float32 for a GPU (the default), float64 for the CPU engine.

    Returns
    -------
    PackedRig

    Raises
    ------
    MotionError
        For a ``dtype`` other than those, or a rig the layout cannot hold (a gust lattice
        that is not consecutive channel rows, axes at different places in the gust field).
    """
    from leafwind.noise import loop_slopes

    try:
        name = None if dtype is None else np.dtype(dtype).name
    except TypeError:
        name = None
    if name not in ("float32", "float64"):
        raise MotionError(param="dtype", value=str(dtype), allowed="float32 or float64")
    dt = np.dtype(name)
    rig = getattr(source, "rig", source)
    has_leaves = hasattr(rig, "leaves")  # else a BranchSet alone
    if leaf_scale is None:
        leaf_scale = getattr(source, "leaf_scale", 1.0) if rig is not source else 1.0
    if petiole_length is None:
        spec = getattr(source, "leaf_spec", None) if rig is not source else None
        petiole_length = float(spec.petiole_length) if spec is not None else 0.0
    if top_ratio is None:
        layout = getattr(source, "layout", None) if rig is not source else None
        top_ratio = layout.top_ratio if layout is not None else 1.0
    chans = noise_channels(rig)
    rows = {id(ch): i for i, ch in enumerate(chans)}
    width = max((c.table.size for c in chans), default=2)
    noise = np.zeros((len(chans), width, 2), dtype=dt)
    info = np.zeros((len(chans), 4), dtype=dt)
    for i, c in enumerate(chans):
        s = c.table.size
        noise[i, :s, 0] = c.table
        noise[i, :s, 1] = loop_slopes(c.table)
        info[i] = (s, c.cycle, c.phase, 0.0)
    br = rig.branches if has_leaves else rig
    nb = len(br)
    bdr = br.drives
    branch_index = rig.branch_index if has_leaves else np.zeros(0, dtype=np.intp)
    # Branches: structural (no leaf on them) or leaf-bearing (the twig pass).
    bearing = np.zeros(nb, dtype=bool)
    bearing[np.unique(branch_index)] = True
    struct = np.flatnonzero(~bearing)
    struct_pos = -np.ones(nb, dtype=np.float64)
    struct_pos[struct] = np.arange(struct.size)
    tw_idx = np.flatnonzero(bearing)
    twig_row = -np.ones(nb)
    twig_row[tw_idx] = np.arange(tw_idx.size)
    sway = np.zeros((nb, 4))
    boff = np.zeros((nb, 4))
    bgust = np.zeros((nb, 2))
    sway[:, 0:2] = br.amplitude
    if bdr is not None:
        gd = _gust_drive(bdr, "branch", same_delay=False)
        bgust[:] = np.stack([gd.gust_node, gd.gust_frac], -1)
        for k in range(2):
            sway[:, 2 + k] = _rows_of(bdr[k], rows)
            boff[:, k] = bdr[k].offset
            boff[:, 2 + k] = bdr[k].delay
    size = np.zeros((nb, 4))
    size[:, 0] = br.thickness / 2
    size[:, 1] = br.length
    size[:, 2] = top_ratio
    size[:, 3] = np.where(br.parent >= 0, struct_pos[np.maximum(br.parent, 0)], -1.0)
    # Leaves.
    n = len(rig.leaves) if has_leaves else 0
    chan = np.zeros((n, 4))
    off = np.zeros((n, 4))
    amp = np.zeros((n, 4))
    disp = np.zeros((n, 4))
    gust = np.zeros((n, 2))
    att = np.zeros((n, 3, 4))
    ldr = ()
    if has_leaves:
        lv = rig.leaves
        ldr = lv.drives
        gd = _gust_drive(ldr, "leaf", same_delay=True)
        for k, d in enumerate(ldr):
            chan[:, k] = _rows_of(d, rows)
            off[:, k] = d.offset
        off[:, 3] = gd.delay
        gust[:] = np.stack([gd.gust_node, gd.gust_frac], -1)
        amp[:] = np.stack([lv.wx, lv.wy, lv.wr, lv.a], -1)
        scale = np.broadcast_to(np.asarray(leaf_scale, dtype=np.float64), (n,))
        disp[:] = np.stack([lv.dx, lv.dy, scale, twig_row[branch_index]], -1)
        att[:] = rig.attachment[:, :3, :]
    chan[:, 3] = petiole_length
    fs = getattr(rig, "flutter", None)
    fchan = foff = famp = None
    lag = step = 0.0
    if fs is not None:
        fchan = np.empty((n, 4))
        foff = np.zeros((n, 4))
        for k, d in enumerate(fs.drives):
            fchan[:, k] = _rows_of(d, rows)
            foff[:, k] = d.offset
        fchan[:, 3] = fs.pivot
        famp = np.stack([fs.pitch, fs.twist, fs.bend, fs.curl], -1).astype(dt)
        fchan, foff = fchan.astype(dt), foff.astype(dt)
        lag, step = float(fs.lag), float(fs.step)
    return PackedRig(
        noise=noise, chan_info=info,
        leaf_mix=_mix(ldr, rows, 3, dt, "leaf"),
        twig_mix=_mix(bdr, rows, 2, dt, "branch"),
        leaf_attachment=np.asarray(att, dtype=dt),
        leaf_amp=amp.astype(dt), leaf_disp=disp.astype(dt),
        leaf_chan=chan.astype(dt), leaf_offset=off.astype(dt),
        leaf_gust=gust.astype(dt),
        flutter_chan=fchan, flutter_offset=foff, flutter_amp=famp,
        flutter_lag=lag, flutter_step=step,
        branch_rest=np.asarray(br.rest[:, :3, :], dtype=dt),
        branch_sway=sway.astype(dt), branch_offset=boff.astype(dt),
        branch_gust=bgust.astype(dt), branch_size=size.astype(dt),
        branch_parent=np.asarray(br.parent, dtype=np.int32), structural=~bearing,
        twig_index=tw_idx.astype(np.int64), struct_index=struct.astype(np.int64))

def packed_channel(p: PackedRig, row: Any, times: Any) -> NDArray[np.float64]:
    """Channel rows ``row`` at ``times`` (broadcast together), as ``chan_eval`` in
    noise.glsl: float64 arithmetic on the packed (float32) tables and info.

    Parameters
    ----------
    p : PackedRig
    row : array_like of int
        Rows of :attr:`PackedRig.noise`.
    times : array_like
        Seconds.

    Returns
    -------
    ndarray of the broadcast shape
    """
    from leafwind.noise import loop_interp

    t = np.asarray(times, dtype=np.float64)
    r = np.asarray(row, dtype=np.intp)
    out = np.empty(np.broadcast_shapes(r.shape, np.shape(t)))
    rb, tb = np.broadcast_arrays(r, t)
    for c in np.unique(rb):
        m = rb == c
        s, cycle, phase = (float(v) for v in p.chan_info[c, :3].astype(np.float64))
        s_int = round(s)
        u = (tb[m] + phase) * (s / cycle)
        out[m] = loop_interp(p.noise[c, :s_int, 0].astype(np.float64), u,
                             slopes=p.noise[c, :s_int, 1].astype(np.float64))
    return out


def packed_drive(p: PackedRig, part: str, axis: int, times: Any) -> NDArray[np.float64]:
    """A drive's noise from the packed arrays alone, as ``drive()`` in drive.glsl.

    Parameters
    ----------
    p : PackedRig
    part : {"leaf", "twig"}
        The leaves' drives (axis 0, 1, 2: x, y, r) or the branches' (axis 0, 1: x, y), of
        every leaf or branch.
    axis : int
    times : array_like of shape (T,)

    Returns
    -------
    ndarray of shape (L, T) or (B, T), |values| ≤ 1
    """
    t = np.asarray(times, dtype=np.float64)[None, :]
    if part == "leaf":
        row, off, delay = p.leaf_chan[:, axis], p.leaf_offset[:, axis], p.leaf_offset[:, 3]
        gust, mix = p.leaf_gust, p.leaf_mix[:, axis]
    else:
        row, off = p.branch_sway[:, 2 + axis], p.branch_offset[:, axis]
        delay, gust, mix = p.branch_offset[:, 2 + axis], p.branch_gust, p.twig_mix[:, axis]
    off, delay = off.astype(np.float64)[:, None], delay.astype(np.float64)[:, None]
    nval = packed_channel(p, row[:, None], t + off)
    com, cw, first, gw, k = (float(v) for v in mix)
    if cw > 0:
        nval = nval * (1.0 - cw) + cw * packed_channel(p, np.array([[int(com)]]), t)
    if gw > 0:
        node = gust[:, 0].astype(np.intp)[:, None]
        frac = gust[:, 1].astype(np.float64)[:, None]
        lo = packed_channel(p, int(first) + node, t - delay)
        hi = packed_channel(p, int(first) + (node + 1) % int(k), t - delay)
        field = np.where(frac > 0, (1.0 - frac) * lo + frac * hi, lo)
        nval = nval * (1.0 - gw) + gw * field
    return nval
