"""Budgets before work: how much memory a job may use, and the size limits of inputs.

Every command estimates what it will need from its arguments (and the scene) before it
starts, and refuses past a budget with one line naming the figure and what to change
(:func:`check_estimate`). This module is the one place the numbers live: the table below
is the code's, ``docs/limits.md`` shows it to users, and a test checks the two agree.

The **memory budget** (:func:`memory_budget`) is, first that applies: the caller's
``max_memory`` (``--max-memory 4G``), the ``LEAFWIND_MEMORY_BUDGET`` environment variable
(bytes or a size such as ``4G``), else :data:`MEMORY_FRACTION` of the memory this process
may really use (:func:`usable_memory`): the smallest of the machine's available memory
(``MemAvailable`` in ``/proc/meminfo``), what the address-space limit leaves
(``RLIMIT_AS``, as ``ulimit -v`` and ``prlimit`` set it, less the address space in use)
and what the process's cgroup leaves (``memory.max`` on cgroup v2,
``memory.limit_in_bytes`` on v1, less its usage, over the cgroup and its ancestors).

Sizes are binary: ``K`` = 1024 bytes, ``M`` = 1024², ``G`` = 1024³ (as ``ulimit`` and
container runtimes read them).

This module imports only the standard library and :mod:`leafwind.errors`.
"""

from __future__ import annotations

import math
import os
import re
import resource
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from leafwind.errors import LeafwindError, ResourceError

__all__ = [
    "BudgetError",
    "Estimate",
    "MemoryBudget",
    "check_estimate",
    "check_file_size",
    "format_bytes",
    "memory_budget",
    "memory_limits",
    "parse_count",
    "parse_size",
    "usable_memory",
]

KiB, MiB, GiB = 1 << 10, 1 << 20, 1 << 30

# ============================================================================ the table
# Budgets (docs/limits.md, "## Budgets").
#: Share of the usable memory a job may plan to use by default: the rest is headroom for
#: what no estimate sees (the interpreter, the GL driver, the page cache, other programs).
MEMORY_FRACTION = 0.5
#: Default work budget of ``render`` and ``export``: leaves × frames (keys).
MAX_LEAF_FRAMES = 10**10
#: A ``.glb`` stores its length in 32 bits: a file cannot be larger than this.
GLB_MAX_BYTES = 2**32 - 1
#: The web page's data (meshes, packed rig, noise tables), bytes: past it a browser takes
#: too long to decode and upload it (``leafwind export -o scene.html``, docs/web.md).
WEB_MAX_BYTES = 512 * MiB
#: Texels a side every WebGL2 GPU supports: the web page lays its textures out within it.
WEB_TEXTURE_SIDE = 2048

# Memory model (measured peak resident memory, rounded up; see docs/limits.md).
#: Building a scene (layout + rig: frames, motion parameters, noise drives), per leaf.
RIG_BYTES_PER_LEAF = 1200
#: ``poses``: the arrays of the file (world, local 4×4; noise, angles, displacement;
#: flutter, bend), per leaf-frame: the file's size uncompressed (streamed, not held:
#: ``poses`` needs it on disk beside the output while it writes, not in memory).
POSES_BYTES_PER_LEAF_FRAME = 352
#: ``poses``: the leaf parameters (and the compiled pass's packed copies), per leaf.
POSES_BYTES_PER_LEAF = 3 * KiB
#: ``poses``: the tile being computed (131,072 leaf-frames, its float64 copy for
#: ``--dtype float32``, up to 131,072 branch-frames) and its compression.
POSES_BLOCK_BYTES = 112 * MiB
#: ``export``: glTF nodes, channels and accessors of one leaf (Python objects).
EXPORT_BYTES_PER_LEAF = 12 * KiB
#: ``export``: 56 bytes of keys per leaf and key, held about twice while joined.
EXPORT_BYTES_PER_LEAF_KEY = 112
#: ``export``: file bytes per leaf and key (lamina and petiole keys, 56, and a share of
#: the branches' keys).
EXPORT_FILE_BYTES_PER_LEAF_KEY = 64
#: ``export --bend``: the morph weights per leaf and key (at most 14 float32, degree 4).
EXPORT_BEND_BYTES_PER_LEAF_KEY = 56
#: ``export`` to USD: per leaf and key, USD's time samples held until the file is written
#: (137 bytes in the file) and the export's working set; the measured peak resident
#: memory is at most 416 (bench_usd, docs/usd.md).
USD_BYTES_PER_LEAF_KEY = 448
#: ``export`` to USD: per leaf, the instancer's static arrays and the baking window.
USD_BYTES_PER_LEAF = 1 * KiB
#: ``export`` to USD: the bake's working set, whatever the scene (windows of about 256k
#: instance-keys, one baking while the one before is written: 73 MiB of numpy arrays
#: measured at the peak for a 2,000-leaf canopy over 241 keys).
USD_WINDOW_BYTES = 96 * MiB
#: The procedural leaf texture (``--texture-size`` N): bytes per N² while it is painted.
TEXTURE_BYTES_PER_PIXEL = 160
#: ``render`` / ``view``: instance buffers, packed rig and a frame's poses, per leaf.
RENDER_BYTES_PER_LEAF = 5 * KiB
#: ``render`` / ``view``: the OpenGL context, shaders and noise tables.
RENDER_BYTES_FIXED = 256 * MiB
#: ``render`` to a GIF: ffmpeg holds every (downscaled) frame until its palette is made.
GIF_BYTES_PER_PIXEL = 4
#: ``noise``: bytes per sample of the β and H fit (float64 copies, Welch segments).
FIT_BYTES_PER_SAMPLE = 64
#: ``noise``: β and H are fitted on at most this many samples of each series (a prefix:
#: fBm has stationary increments), in chunks of series of at most this many samples.
FIT_MAX_SAMPLES = 2**20
#: ``noise --plot``, ``poses --plot``: matplotlib's figure and its PNG.
PLOT_BYTES = 64 * MiB

# Input files (docs/limits.md, "## Input files").
#: Largest outline file (``--outline``, ``leaf.outline``): CSV, JSON or SVG text.
OUTLINE_MAX_BYTES = 8 * MiB
#: Largest tree preset file (``layout.preset = "my-tree.toml"``, docs/trees.md).
TREE_PRESET_MAX_BYTES = 1 * MiB
#: Most structural branches (stem segments) one tree may grow: a preset whose bound
#: (Σ levels curve_res · Π branches, forks included) is past it is refused before it grows.
TREE_STRUCTURE_MAX = 20_000
#: Most points an outline file may give (after SVG curves are flattened).
OUTLINE_MAX_POINTS = 100_000
#: Largest image file (``--image``, ``--texture``, ``leaf.photo``, ``leaf.texture``).
IMAGE_MAX_BYTES = 1 * GiB
#: Most pixels (width × height) an image may have; checked from its header, before it is
#: decoded (a 100-megapixel camera's photo fits, a decompression bomb does not).
IMAGE_MAX_PIXELS = 100_000_000
#: Bytes per source pixel while an image is decoded (Pillow keeps 4 per pixel) and
#: converted to RGBA a band at a time.
IMAGE_DECODE_BYTES_PER_PIXEL = 5
#: A photo is traced at most this many pixels on its longer side (downscaled first).
PHOTO_WORKING_SIDE = 2048
#: Bytes per working pixel while a photo is traced (float RGBA, masks, distances).
PHOTO_BYTES_PER_PIXEL = 128
#: A texture file is downscaled to at most this many pixels on its longer side.
TEXTURE_MAX_SIDE = 4096
#: Bytes per pixel of a texture file as kept (RGBA, its copies, the GPU upload).
TEXTURE_FILE_BYTES_PER_PIXEL = 16
# ========================================================================================
#: The names of the table above, in its order (``docs/limits.md`` shows each; a test
#: checks the values there).
LIMITS = ("MEMORY_FRACTION", "MAX_LEAF_FRAMES", "GLB_MAX_BYTES", "RIG_BYTES_PER_LEAF",
          "POSES_BYTES_PER_LEAF_FRAME", "POSES_BYTES_PER_LEAF", "POSES_BLOCK_BYTES",
          "EXPORT_BYTES_PER_LEAF", "EXPORT_BYTES_PER_LEAF_KEY",
          "EXPORT_FILE_BYTES_PER_LEAF_KEY", "EXPORT_BEND_BYTES_PER_LEAF_KEY",
          "USD_BYTES_PER_LEAF_KEY", "USD_BYTES_PER_LEAF",
          "USD_WINDOW_BYTES",
          "TEXTURE_BYTES_PER_PIXEL",
          "RENDER_BYTES_PER_LEAF", "RENDER_BYTES_FIXED", "GIF_BYTES_PER_PIXEL",
          "FIT_BYTES_PER_SAMPLE", "FIT_MAX_SAMPLES", "PLOT_BYTES", "OUTLINE_MAX_BYTES",
          "OUTLINE_MAX_POINTS", "IMAGE_MAX_BYTES", "IMAGE_MAX_PIXELS",
          "IMAGE_DECODE_BYTES_PER_PIXEL", "PHOTO_WORKING_SIDE", "PHOTO_BYTES_PER_PIXEL",
          "TEXTURE_MAX_SIDE", "TEXTURE_FILE_BYTES_PER_PIXEL")

_ENV = "LEAFWIND_MEMORY_BUDGET"
#: A cgroup v1 "no limit" is the largest page-aligned int64; anything this big is none.
_UNLIMITED = 1 << 60


class BudgetError(ResourceError):
    """A job would exceed a budget or a size limit (raised by :func:`check_estimate` and
    :func:`check_file_size`).

    The message names the figure, the limit and the settings that lower the need. The
    error keeps what it was built from: ``kind`` (``"memory"``, ``"work"`` or
    ``"file"``), ``estimate`` (:class:`Estimate`), ``needed`` and ``limit`` (bytes, or
    leaf-frames for work), ``budget`` (the :class:`MemoryBudget` of a memory refusal) and
    ``knobs`` (the settings named, as shown); :meth:`renamed` builds the same refusal
    naming the settings as a caller calls them (the CLI: ``--duration`` for ``duration``,
    ``--max-memory`` for ``max_memory``).
    """

    def __init__(self, kind: str, estimate: Estimate, needed: int, limit: int, *,
                 budget: MemoryBudget | None = None, knobs: Sequence[str] = (),
                 names: Mapping[str, str] | None = None) -> None:
        self.kind, self.estimate, self.needed, self.limit = kind, estimate, needed, limit
        self.budget = budget
        self.names = dict(names or {})
        self._knobs = tuple(knobs)
        self.knobs = tuple(dict.fromkeys(self.names.get(k, k) for k in self._knobs))
        super().__init__(_refusal(self))

    def renamed(self, names: Mapping[str, str]) -> BudgetError:
        """The same refusal, naming the settings by ``names`` (API name → shown name)."""
        return BudgetError(self.kind, self.estimate, self.needed, self.limit,
                           budget=self.budget, knobs=self._knobs,
                           names={**self.names, **names})


# ------------------------------------------------------------------------ sizes in text
_SIZE = re.compile(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kmgtp]?)(i?b?)\s*",
                   re.IGNORECASE)
_UNITS = {"": 1, "k": KiB, "m": MiB, "g": GiB, "t": 1 << 40, "p": 1 << 50}


def parse_size(text: str | int, name: str = "max_memory", *,
               error: type[LeafwindError] = ResourceError) -> int:
    """Bytes from ``"4G"``, ``"512M"``, ``"1.5GiB"``, ``"2e9"`` or an int (binary units).

    Raises ``error`` naming ``name`` for anything else, or a size that is not > 0.
    """
    allowed = "a size > 0 such as 4G, 512M or 1000000 (bytes)"
    if isinstance(text, int) and not isinstance(text, bool):
        value = float(text)
    else:
        m = _SIZE.fullmatch(str(text)) if isinstance(text, str) else None
        if m is None or (m[3] and not m[2] and m[3].lower() != "b"):
            raise error(param=name, value=text, allowed=allowed)
        value = float(m[1]) * _UNITS[m[2].lower()]
    if not math.isfinite(value) or value < 1:
        raise error(param=name, value=text, allowed=allowed)
    return int(value)


def parse_count(text: str | int, name: str = "max_leaf_frames", *,
                error: type[LeafwindError] = ResourceError) -> int:
    """A count from ``"1e10"``, ``"20000000000"``, ``"5e9"`` or an int; must be ≥ 1."""
    allowed = "a count ≥ 1 such as 1e10 or 20000000000"
    try:
        value = float(text) if not isinstance(text, bool) else math.nan
    except (TypeError, ValueError):
        raise error(param=name, value=text, allowed=allowed) from None
    if not math.isfinite(value) or value < 1:
        raise error(param=name, value=text, allowed=allowed)
    return int(value)


def format_bytes(n: float) -> str:
    """``"9.4 GiB"``, ``"512 MiB"``, ``"800 B"``: binary units, 3 significant figures."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            if unit == "B":
                return f"{int(n)} B"
            return f"{n:.3g} {unit}" if n < 1000 else f"{n:.0f} {unit}"
        n /= 1024
    return f"{n:.3g} TiB"  # pragma: no cover


def format_count(n: int) -> str:
    """``"3,000,000"`` up to 10^9, ``"3e+10"`` past it."""
    return f"{n:,}" if n < 10**9 else f"{n:.3g}"


# -------------------------------------------------------------------- where memory ends
def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def _kv_bytes(text: str | None, key: str, unit: int = 1) -> int | None:
    """The number after ``key`` (``Key: 123 kB`` or ``key 123``) times ``unit``."""
    if text is None:
        return None
    m = re.search(rf"^{re.escape(key)}:?\s+(\d+)", text, re.MULTILINE)
    return None if m is None else int(m[1]) * unit


def _number(text: str | None) -> int | None:
    if text is None:
        return None
    text = text.strip()
    if text == "max" or not text.isdigit():
        return None
    value = int(text)
    return None if value >= _UNLIMITED else value


def _cgroup_left(proc: Path, cgroup_root: Path) -> int | None:
    """Bytes the process's cgroup (and its ancestors) leave, or None without a limit."""
    listing = _read(proc / "self" / "cgroup")
    if listing is None:
        return None
    best: int | None = None
    for line in listing.splitlines():
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        hier, controllers, rel = parts
        if hier == "0" and controllers == "":  # cgroup v2 (unified)
            base, limit_f, usage_f, stat_key = cgroup_root, "memory.max", "memory.current", \
                "inactive_file"
            if not (base / "cgroup.controllers").exists() and (base / "unified").is_dir():
                base = base / "unified"  # a hybrid host mounts v2 there
        elif "memory" in controllers.split(","):  # cgroup v1, memory controller
            base, limit_f, usage_f, stat_key = cgroup_root / "memory", \
                "memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file"
        else:
            continue
        node = base / rel.lstrip("/")
        if not node.is_dir():
            node = base  # in a container the cgroup's own folder is mounted as the root
        while True:
            limit = _number(_read(node / limit_f))
            if limit is not None:
                usage = _number(_read(node / usage_f)) or 0
                cache = _kv_bytes(_read(node / "memory.stat"), stat_key) or 0
                left = max(0, limit - max(0, usage - cache))
                best = left if best is None else min(best, left)
            if node == base or base not in node.parents:
                break
            node = node.parent
    return best


_READ = object()


def memory_limits(*, proc: str | os.PathLike[str] = "/proc",
                  cgroup_root: str | os.PathLike[str] = "/sys/fs/cgroup",
                  rlimit_as: int | object | None = _READ) -> dict[str, int | None]:
    """What each source leaves this process, in bytes (None: no limit, or not known).

    Keys: ``"MemAvailable"`` (``/proc/meminfo``), ``"RLIMIT_AS"`` (the soft address-space
    limit less ``VmSize``) and ``"cgroup"`` (``memory.max`` / ``memory.limit_in_bytes``
    less usage, the tightest over the cgroup's ancestors). For tests, ``proc`` and
    ``cgroup_root`` point elsewhere and ``rlimit_as`` replaces the process's limit (None:
    no limit).
    """
    proc = Path(proc)
    out: dict[str, int | None] = {}
    out["MemAvailable"] = _kv_bytes(_read(proc / "meminfo"), "MemAvailable", KiB)
    if rlimit_as is _READ:
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        rlimit_as = None if soft == resource.RLIM_INFINITY else int(soft)
    if isinstance(rlimit_as, int):
        used = _kv_bytes(_read(proc / "self" / "status"), "VmSize", KiB) or 0
        out["RLIMIT_AS"] = max(0, rlimit_as - used)
    else:
        out["RLIMIT_AS"] = None
    out["cgroup"] = _cgroup_left(proc, Path(cgroup_root))
    return out


def usable_memory(**sources: object) -> tuple[int | None, str]:
    """The memory this process may really use: the smallest of :func:`memory_limits`,
    and the name of that source (None, "" when no source is known)."""
    limits = {k: v for k, v in memory_limits(**sources).items()  # type: ignore[arg-type]
              if v is not None}
    if not limits:
        return None, ""
    name = min(limits, key=lambda k: limits[k])
    return limits[name], name


@dataclass(frozen=True)
class MemoryBudget:
    """A memory budget in bytes, and where it comes from (said in refusals)."""

    bytes: int
    source: str

    def __str__(self) -> str:
        return f"{format_bytes(self.bytes)} ({self.source})"


#: Without any source (no /proc, no limits): a budget that refuses only the absurd.
_FALLBACK = 16 * GiB


def memory_budget(max_memory: int | str | MemoryBudget | None = None, *,
                  name: str = "max_memory", **sources: object) -> MemoryBudget:
    """The memory budget: ``max_memory`` (bytes, ``"4G"``, or a budget made earlier, passed
    through), else ``LEAFWIND_MEMORY_BUDGET``, else :data:`MEMORY_FRACTION` of
    :func:`usable_memory`."""
    if isinstance(max_memory, MemoryBudget):
        return max_memory
    if max_memory is not None:
        return MemoryBudget(parse_size(max_memory, name), f"{name} {max_memory}")
    raw = os.environ.get(_ENV)
    if raw is not None:
        return MemoryBudget(parse_size(raw.strip(), _ENV), f"{_ENV}={raw.strip()}")
    usable, source = usable_memory(**sources)
    if usable is None:
        return MemoryBudget(_FALLBACK, "no memory limit found; the default")
    share = int(usable * MEMORY_FRACTION)
    return MemoryBudget(share, f"{MEMORY_FRACTION:.0%} of the {format_bytes(usable)} "
                               f"this process may use, by {source}")


# ------------------------------------------------------------------------ the estimate
@dataclass(frozen=True)
class Part:
    """One term of an estimate: what it is, its bytes, and the settings that lower it."""

    label: str
    bytes: int
    knobs: tuple[str, ...] = ()


@dataclass(frozen=True)
class Estimate:
    """What a job will need: memory (a sum of :class:`Part`) and, for jobs that go frame
    by frame, the work in leaf-frames (leaves × frames, or × keys for an export)."""

    what: str
    parts: tuple[Part, ...]
    leaves: int = 0
    frames: int = 0
    leaf_frames: int | None = None
    #: What the frames are called in a refusal ("frames"; "keys" for an export).
    frame_word: str = "frames"
    #: The settings that set the leaf count (``layout.count`` for a canopy).
    leaf_knobs: tuple[str, ...] = ()

    @property
    def memory(self) -> int:
        return int(sum(p.bytes for p in self.parts))


def _names(knobs: Sequence[str], names: Mapping[str, str]) -> str:
    shown = list(dict.fromkeys(names.get(k, k) for k in knobs))
    if len(shown) <= 1:
        return "".join(shown)
    return ", ".join(shown[:-1]) + " or " + shown[-1]


def _refusal(e: BudgetError) -> str:
    """The one-line message of a refusal."""
    est, names = e.estimate, e.names
    raised = [k for k in e._knobs if k in ("max_memory", "max_leaf_frames")]
    given = [k for k in e._knobs if k == "tolerance"]
    lower = [k for k in e._knobs if k not in (*raised, *given)]
    change = ", or ".join(x for x in (
        f"lower {_names(lower, names)}" if lower else "",
        f"give {_names(given, names)}" if given else "",
        f"raise {_names(raised, names)}" if raised else "") if x)
    work = f"{est.leaves:,} leaves × {est.frames:,} {est.frame_word}"
    if e.kind == "memory":
        detail = ", ".join(f"{p.label}: {format_bytes(p.bytes)}"
                           for p in sorted(est.parts, key=lambda p: -p.bytes)
                           if p.bytes >= 0.05 * e.needed)
        return (f"{est.what} would need about {format_bytes(e.needed)} of memory ({detail}), "
                f"over the memory budget of {e.budget}; {change}")
    if e.kind == "work":
        return (f"{est.what} would be {format_count(e.needed)} leaf-frames of work ({work}), "
                f"over the work budget of {format_count(e.limit)}; {change}")
    return (f"{est.what} would write a .glb of about {format_bytes(e.needed)} ({work}), over "
            f"the {format_bytes(e.limit)} a .glb can hold (its length is 32-bit); {change}, "
            f"or write .gltf (with a .bin beside it)")


def check_estimate(estimate: Estimate, budget: MemoryBudget, *,
                   max_leaf_frames: int | None = None,
                   names: Mapping[str, str] | None = None) -> Estimate:
    """Raise :class:`BudgetError` when ``estimate`` exceeds ``budget`` (bytes) or
    ``max_leaf_frames`` (work); return it otherwise.

    The message names the figure, the budget and the settings to change: those of the
    largest part of the estimate, and the budget's own (``max_memory``,
    ``max_leaf_frames``). ``names`` maps those API / scene-key names to what the caller
    wants shown (see :meth:`BudgetError.renamed`).
    """
    if estimate.memory > budget.bytes:
        top = max(estimate.parts, key=lambda p: p.bytes)
        raise BudgetError("memory", estimate, estimate.memory, budget.bytes, budget=budget,
                          knobs=(*top.knobs, "max_memory"), names=names)
    work = estimate.leaf_frames
    if max_leaf_frames is not None and work is not None and work > max_leaf_frames:
        raise BudgetError("work", estimate, work, max_leaf_frames,
                          knobs=(*estimate.leaf_knobs, "duration", "fps", "max_leaf_frames"),
                          names=names)
    return estimate


def check_file_size(estimate: Estimate, size: int, limit: int = GLB_MAX_BYTES, *,
                    knobs: Sequence[str] = (), names: Mapping[str, str] | None = None) -> None:
    """Raise :class:`BudgetError` (kind ``"file"``) when a file of ``size`` bytes would
    exceed what its format can hold (a .glb: :data:`GLB_MAX_BYTES`)."""
    if size > limit:
        raise BudgetError("file", estimate, int(size), int(limit), knobs=knobs, names=names)
