"""glTF 2.0 buffer packing: numpy arrays → accessors, one binary buffer, ``.glb`` or files.

pygltflib holds the document (nodes, meshes, materials, animations; entries that come by the
thousand, such as accessors, buffer views and a baked scene's nodes, may be
:class:`JsonDict` s, written as they are, or JSON text in a :class:`JsonList`, filled from
a template by :func:`json_entries`); this module owns the bytes: every array goes
into its own 4-byte aligned buffer view of one buffer (a run of animation accessors
shares one, :meth:`GltfPacker.add_accessor_run`), with the accessor's ``min``/``max``
computed from the values exactly as stored (float32), as the Khronos validator demands.
Images are kept aside until the end, so the same document can become a single ``.glb``
(images embedded in the binary chunk) or a ``.gltf`` with a ``.bin`` and ``.png`` files
beside it. Those side files' names carry a hash of their bytes (``scene.3f9c0a1b2d4e.bin``,
``scene_leaf.0d1e2f3a4b5c.png``, :func:`side_name`), so a ``.gltf`` always names its own
buffer and images: a reader never pairs a ``.gltf`` with another export's ``.bin``,
whatever was interrupted or ran at the same time.

It knows nothing of leaves or animation, and imports only numpy, pygltflib and
:mod:`leafwind.errors`, so every layer may use it: the static leaf writer
(:func:`leafwind.geometry.export.glb_bytes`) and the baked animation
(:mod:`leafwind.export.gltf`) both build on :class:`GltfPacker`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import itertools
import json
import operator
import os
import re
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np
import pygltflib as gl
from numpy.typing import ArrayLike, NDArray

from leafwind._budget import GLB_MAX_BYTES
from leafwind.errors import ExportError

__all__ = ["ARRAY_BUFFER", "ELEMENT_ARRAY_BUFFER", "GltfPacker", "JsonDict", "JsonList",
           "JsonRun", "json_entries", "remove_old_sides", "side_name", "side_name_pattern"]

#: Hex digits of SHA-256 in a side file's name: 48 bits, so two versions of one export
#: in a folder never share a name by chance.
HASH_DIGITS = 12

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963

_COMPONENT = {
    np.dtype(np.int8): 5120,
    np.dtype(np.uint8): 5121,
    np.dtype(np.int16): 5122,
    np.dtype(np.uint16): 5123,
    np.dtype(np.uint32): 5125,
    np.dtype(np.float32): 5126,
}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 9: "MAT3", 16: "MAT4"}
_TYPE_NAMES = np.array([_TYPE.get(k, "") for k in range(17)])
_GLB_MAGIC = 0x46546C67  # "glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942


def _pad(n: int, align: int = 4) -> int:
    return (-n) % align


_FIELDS: dict[type, tuple[str, ...] | None] = {}
_SCALARS = frozenset({str, int, float, bool})


class JsonDict(dict):
    """A document entry already as its JSON: written as it is, not walked.

    Its keys are in the order of the pygltflib class it stands for (the order in which
    :func:`_plain` would write that object, so the bytes are the same), and nothing in it is
    None, an empty list or an empty dict; values are Python scalars, lists and dicts only.
    A baked scene has several entries per leaf (accessors, buffer views, nodes, samplers,
    channels): as objects, building and walking them was most of the packing.
    """

    __slots__ = ()


class JsonList(list):
    """A document list (accessors, buffer views, nodes, samplers, channels) that may hold
    entries as JSON text (:func:`json_entries`), written as it is: a ``str`` is one whole
    entry; a :class:`JsonRun` is the text of several consecutive entries, followed by None
    for each but the first (so every index is still that of its entry). Its other entries
    are pygltflib objects or :class:`JsonDict` s, as in any list.

    The text is what :func:`_plain` and ``json.dumps`` would write for the entry (keys in
    pygltflib's order, compact separators, floats as ``repr``), so the bytes are the same;
    filling a template from numpy columns costs a fraction of building and encoding dicts.
    """

    __slots__ = ()

    def entries(self) -> list[Any]:
        """The entries, text parsed into :class:`JsonDict` s (runs into one per entry);
        objects and dicts as they are. A view for tests and inspection, not for speed."""
        out: list[Any] = []
        for v in self:
            if type(v) is JsonRun:
                out += [JsonDict(d) for d in json.loads(f"[{v}]")]
            elif type(v) is str:
                out.append(JsonDict(json.loads(v)))
            elif v is not None:
                out.append(v)
        return out


class JsonRun(str):
    """The JSON text of consecutive entries of a :class:`JsonList`, comma-separated."""

    __slots__ = ()


def json_entries(template: str, n: int, *columns: Any, run: bool = False) -> list[Any]:
    """``n`` JSON entries, ``template % row`` for each row of ``columns``.

    Parameters
    ----------
    template : str
        One entry's JSON with ``%d`` (int), ``%r`` (float, written as ``json.dumps``
        writes it), ``%.9g`` or the like (float, fewer digits and faster) or ``%s`` (text
        already in JSON) fields, one per column, in order.
    n : int
        Entries.
    columns : sequence of length n
        Python ints, floats or str, or numpy arrays (converted with ``tolist``; floats
        must be finite, as JSON has no NaN).
    run : bool
        One :class:`JsonRun` and ``n - 1`` None (no string object per entry), else one
        ``str`` per entry (entries that may be replaced one by one).

    Returns
    -------
    list of length n
        The entries, for a :class:`JsonList`.
    """
    if n <= 0:
        return []
    k = len(columns)
    values: list[Any] = [None] * (n * k)
    for j, col in enumerate(columns):
        if isinstance(col, np.ndarray):
            if col.dtype.kind == "f" and not np.isfinite(col).all():
                raise ExportError("accessor values must be finite")
            col = col.tolist()
        if len(col) != n:
            raise ExportError(f"json_entries: column {j} has {len(col)} values, not {n}")
        values[j::k] = col
    # One format call per block of entries: a fraction of the cost of a call per entry,
    # and short enough that a thread waiting for the GIL (the bake's worker) gets it soon.
    sep = "," if run else _ENTRY_SEP
    step = _FORMAT_BLOCK
    texts = [((template + sep) * min(step, n - lo))[:-1] % tuple(values[lo * k:(lo + step) * k])
             for lo in range(0, n, step)]
    if run:
        return [JsonRun(texts[0] if len(texts) == 1 else ",".join(texts)), *[None] * (n - 1)]
    return sep.join(texts).split(sep)


#: Between entries while a template is filled: no template or value contains it.
_ENTRY_SEP = "\x1e"
#: Entries formatted by one call (about a millisecond).
_FORMAT_BLOCK = 512

_WRITTEN = _SCALARS | {JsonDict}  # written as they are

#: Where a JsonList's text goes in the document's JSON (:meth:`GltfPacker._json`).
_RAW_TOKEN = "\x00leafwind-json-%d\x00"
_RAW_FOUND = re.compile(r'"\\u0000leafwind-json-(\d+)\\u0000"')


def _dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, ensure_ascii=False)


def _json_list(obj: JsonList, raw: list[str] | None) -> Any:
    """A JsonList's entries as one JSON text (``raw`` given: stored there, and a token for
    it returned), or as plain values (``raw`` None: the text parsed, for comparisons)."""
    if raw is None:
        return [_plain(v) for v in obj.entries()]
    # The placeholders of runs dropped, then the entries that are not text found (map,
    # filter and compress: no Python call per entry), each run of them written by
    # json.dumps at once.
    items = list(filter(functools.partial(operator.is_not, None), obj))
    others = list(itertools.compress(range(len(items)), map(
        operator.not_, map(isinstance, items, itertools.repeat(str)))))
    parts: list[Any] = items
    if others:
        parts, done = [], 0
        edges = [0, *(k + 1 for k in range(len(others) - 1) if others[k + 1] != others[k] + 1),
                 len(others)]
        for a, b in itertools.pairwise(edges):
            lo, hi = others[a], others[b - 1] + 1
            parts += items[done:lo]
            parts.append(_dumps(_plain(items[lo:hi]))[1:-1])
            done = hi
        parts += items[done:]
    raw.append(",".join(parts))  # the brackets are put around it when spliced
    return _RAW_TOKEN % (len(raw) - 1)


def _plain(obj: Any, raw: list[str] | None = None) -> Any:
    """pygltflib objects → JSON-ready dicts and lists, dropping None, [] and {}.

    Dispatch is by exact type, scalars first (most values of a baked scene's 10^5 objects
    are ints and floats), each dataclass's field names cached once per type. A
    :class:`JsonList` becomes a token of its text kept in ``raw`` (given), else its
    entries parsed.
    """
    t = type(obj)
    if t in _WRITTEN:
        return obj
    if t is list or t is tuple:
        return [v if type(v) in _WRITTEN else _plain(v, raw) for v in obj]
    if t is JsonList:
        return _json_list(obj, raw)
    if t is dict:
        items: Any = obj.items()
    else:
        if t not in _FIELDS:
            _FIELDS[t] = (tuple(f.name for f in dataclasses.fields(obj))
                          if dataclasses.is_dataclass(obj) else None)
        names = _FIELDS[t]
        if names is not None:
            items = ((k, getattr(obj, k)) for k in names)
        elif isinstance(obj, np.generic):
            return obj.item()
        elif isinstance(obj, list | tuple):
            return [_plain(v, raw) for v in obj]
        elif isinstance(obj, dict):
            items = obj.items()
        elif hasattr(obj, "__dict__"):  # pygltflib.Attributes: a plain class, custom keys
            items = vars(obj).items()
        else:
            return obj
    out = {}
    for k, v in items:
        if v is None:
            continue
        if type(v) in _SCALARS:
            out[k] = v
            continue
        if isinstance(v, list | dict) and not v:
            continue
        v = _plain(v, raw)
        if isinstance(v, list | dict) and not v:
            continue
        out[k] = v
    return out


class GltfPacker:
    """A glTF document under construction plus the binary data its accessors point into.

    Parameters
    ----------
    generator : str
        ``asset.generator``.

    Attributes
    ----------
    doc : pygltflib.GLTF2
        The document; add nodes, meshes, materials, animations to it directly, using the
        indices the ``add_*`` methods return for binary data.
    """

    def __init__(self, generator: str = "leafwind") -> None:
        self.doc = gl.GLTF2(asset=gl.Asset(version="2.0", generator=generator))
        self.doc.accessors = JsonList()
        self.doc.bufferViews = JsonList()
        self._blobs: list[bytes | memoryview] = []  # the buffer's pieces
        self._size = 0
        # (image index, png or a function giving it, name)
        self._images: list[tuple[int, Any, str]] = []
        self._dedupe: dict[tuple[bytes, int | None, bool], int] = {}
        # The view add_accessor_run extends: (index, view, where the buffer ended after it).
        self._run: tuple[int, JsonDict, int] | None = None

    # ------------------------------------------------------------------ binary data
    def add_view(self, data: bytes, *, target: int | None = None) -> int:
        """Append ``data`` as a buffer view (4-byte aligned); return its index."""
        pad = _pad(self._size)
        if pad:
            self._blobs.append(b"\0" * pad)
            self._size += pad
        # pygltflib.BufferView's field order (JsonDict).
        view = JsonDict(buffer=0, byteOffset=self._size, byteLength=len(data))
        if target is not None:
            view["target"] = target
        self._blobs.append(bytes(data))
        self._size += len(data)
        self.doc.bufferViews.append(view)
        return len(self.doc.bufferViews) - 1

    def add_accessor(self, array: ArrayLike, *, target: int | None = None,
                     minmax: bool = False, normalized: bool = False,
                     dedupe: bool = False, finite: bool = False) -> int:
        """Store ``array`` (N, k) or (N,) as an accessor; return its index.

        Parameters
        ----------
        array : array_like
            dtype float32, uint32, uint16, uint8, int16 or int8 (convert beforehand: the
            stored values are exactly these). Rows are elements, columns components
            (1, 2, 3, 4, 9 or 16).
        target : int, optional
            ``ARRAY_BUFFER`` for vertex attributes, ``ELEMENT_ARRAY_BUFFER`` for indices;
            None for animation data and the like.
        minmax : bool
            Write ``min``/``max`` (required for POSITION and animation inputs).
        dedupe : bool
            Reuse an earlier accessor holding the same bytes (shared key times).
        finite : bool
            The caller has checked that every value is finite (a batch at once).
        """
        a = np.ascontiguousarray(array)
        if a.dtype not in _COMPONENT:
            raise ExportError(f"accessor dtype must be one of {sorted(map(str, _COMPONENT))}, "
                              f"got {a.dtype}")
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[1] not in _TYPE or a.shape[0] == 0:
            raise ExportError(f"accessor array must be (N ≥ 1, k in {sorted(_TYPE)}), "
                              f"got shape {a.shape}")
        if not finite and a.dtype.kind == "f" and not np.isfinite(a).all():
            raise ExportError("accessor values must be finite")
        raw = a.tobytes()
        key = (raw + str(a.shape).encode(), target, minmax) if dedupe else None
        if key is not None and key in self._dedupe:
            return self._dedupe[key]
        # pygltflib.Accessor's field order (JsonDict); it writes normalized even when false.
        acc = JsonDict(bufferView=self.add_view(raw, target=target), byteOffset=0,
                       componentType=_COMPONENT[a.dtype], normalized=bool(normalized),
                       count=int(a.shape[0]), type=_TYPE[a.shape[1]])
        if minmax:
            # tolist: Python floats (ints) of exactly the stored values
            acc["max"] = a.max(axis=0).tolist()
            acc["min"] = a.min(axis=0).tolist()
        self.doc.accessors.append(acc)
        index = len(self.doc.accessors) - 1
        if key is not None:
            self._dedupe[key] = index
        return index

    def add_accessor_run(self, values: NDArray[np.float32], counts: ArrayLike,
                         widths: ArrayLike, *, period: int | None = None) -> int:
        """Many float32 accessors at once, one after the other in one buffer view; return
        the first's index (the others follow it).

        The accessors of :meth:`add_accessor` (``finite=True``, no target, no min/max)
        called on each in turn, but sharing a buffer view (each at its ``byteOffset``), and
        the view of the run before is extended when nothing was stored between the two:
        a baked clip's channels take one view, not one each, whatever the chunks.

        Parameters
        ----------
        values : ndarray, float32, (Σ counts·widths,)
            The accessors' values one after the other, each row-major; finite (checked by
            the caller). Kept, not copied: not to be changed afterwards.
        counts, widths : array_like of int, (A,)
            Each accessor's elements (≥ 1) and components (1, 2, 3, 4, 9 or 16).
        period : int, optional
            The counts and the widths repeat every ``period`` accessors: their JSON is
            filled from one template per period (the same text, faster).
        """
        v = np.ascontiguousarray(values)
        n = np.asarray(counts, dtype=np.int64)
        k = np.asarray(widths, dtype=np.int64)
        if v.dtype != np.float32 or v.ndim != 1:
            raise ExportError(f"accessor run values must be 1-D float32, got {v.dtype} "
                              f"{v.shape}")
        if (n.shape != k.shape or n.ndim != 1 or (n < 1).any() or int((n * k).sum()) != v.size
                or (k < 1).any() or (k > 16).any() or (_TYPE_NAMES[k] == "").any()):
            raise ExportError(f"accessor run: counts {n.shape} and widths {k.shape} do not "
                              f"fit {v.size} values")
        first = len(self.doc.accessors)
        if not n.size:
            return first
        index, _, at = self._extend_run(v)
        lengths = 4 * n * k  # float32: each accessor 4-byte aligned in the view
        offsets = at + np.cumsum(lengths) - lengths
        # The JSON of add_accessor's JsonDicts (pygltflib's field order), at their offsets.
        entry = (f'{{"bufferView":{index},"byteOffset":%d,"componentType":5126,'
                 '"normalized":false,"count":%d,"type":"%s"}')
        if (period is not None and n.size % period == 0
                and (n.reshape(-1, period) == n[:period]).all()
                and (k.reshape(-1, period) == k[:period]).all()):
            block = ",".join(entry % (-1, c, _TYPE[w])
                             for c, w in zip(n[:period].tolist(), k[:period].tolist(),
                                             strict=True))
            block = block.replace('"byteOffset":-1', '"byteOffset":%d')
            run = json_entries(block, n.size // period, *offsets.reshape(-1, period).T,
                               run=True)
            self.doc.accessors += [run[0], *[None] * (n.size - 1)]
        else:
            self.doc.accessors += json_entries(entry, n.size, offsets, n,
                                               _TYPE_NAMES[k].tolist(), run=True)
        return first

    def _extend_run(self, v: NDArray[np.float32]) -> tuple[int, JsonDict, int]:
        """Append the float32 values ``v`` (C-contiguous) to the run's buffer view (a new
        view when something else was stored since the run before); return the view's
        index, the view and where in it the values start."""
        if self._run is None or self._run[2] != self._size:  # a new view
            pad = _pad(self._size)
            if pad:
                self._blobs.append(b"\0" * pad)
                self._size += pad
            # pygltflib.BufferView's field order (JsonDict); its length grows with the runs.
            view = JsonDict(buffer=0, byteOffset=self._size, byteLength=0)
            self.doc.bufferViews.append(view)
            self._run = (len(self.doc.bufferViews) - 1, view, self._size)
        index, view, _ = self._run
        at = view["byteLength"]
        # Kept as it is (the file is joined from buffer pieces): no copy; the caller's
        # values must not change afterwards.
        self._blobs.append(memoryview(v).cast("B"))  # len() in bytes, as the others
        self._size += 4 * v.size
        view["byteLength"] += 4 * v.size
        self._run = (index, view, self._size)
        return index, view, at

    def add_accessor_in_run(self, values: NDArray[np.float32]) -> int:
        """One accessor of :meth:`add_accessor_run` (``values`` (N ≥ 1, k), float32,
        finite, kept, not copied): the same view, bytes and JSON, without the arrays of
        counts and offsets that pay off for many (a baked channel that keeps every key
        among channels that drop some is stored one at a time)."""
        v = values
        if (type(v) is not np.ndarray or v.dtype != np.float32 or v.ndim != 2
                or v.shape[0] < 1 or v.shape[1] not in _TYPE or not v.flags.c_contiguous):
            raise ExportError(f"accessor values must be C-contiguous float32 (N ≥ 1, k in "
                              f"{sorted(_TYPE)}), got {getattr(v, 'dtype', type(v))} "
                              f"{getattr(v, 'shape', '')}")
        index, _, at = self._extend_run(v.reshape(-1))
        self.doc.accessors.append(JsonRun(
            f'{{"bufferView":{index},"byteOffset":{at},"componentType":5126,'
            f'"normalized":false,"count":{v.shape[0]},"type":"{_TYPE[v.shape[1]]}"}}'))
        return len(self.doc.accessors) - 1

    def add_png(self, png: bytes | Callable[[], bytes], name: str) -> int:
        """An image from PNG bytes (embedded in a .glb, a file beside a .gltf), or from a
        function that returns them (``future.result``: an image still being painted),
        called once when the bytes are laid out."""
        if not callable(png):
            png = _checked_png(png, name)
        self.doc.images.append(gl.Image(name=name, mimeType="image/png"))
        index = len(self.doc.images) - 1
        self._images.append((index, png, name))
        return index

    def _image_bytes(self) -> list[tuple[int, bytes, str]]:
        """The images with their bytes (a pending image's function called, once)."""
        for k, (index, png, name) in enumerate(self._images):
            if callable(png):
                self._images[k] = (index, _checked_png(png(), name), name)
        return self._images

    def add_mesh_primitive(self, positions: ArrayLike, normals: ArrayLike | None = None,
                           uvs: ArrayLike | None = None, indices: ArrayLike | None = None,
                           *, material: int | None = None) -> gl.Primitive:
        """A triangle primitive from vertex arrays (float32) and (F, 3) indices."""
        pos = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
        attrs = gl.Attributes(POSITION=self.add_accessor(pos, target=ARRAY_BUFFER, minmax=True))
        if normals is not None:
            attrs.NORMAL = self.add_accessor(np.asarray(normals, dtype=np.float32),
                                             target=ARRAY_BUFFER)
        if uvs is not None:
            attrs.TEXCOORD_0 = self.add_accessor(np.asarray(uvs, dtype=np.float32),
                                                 target=ARRAY_BUFFER)
        prim = gl.Primitive(attributes=attrs, mode=gl.TRIANGLES)
        if indices is not None:
            idx = np.asarray(indices).reshape(-1)
            dtype = np.uint16 if len(pos) < 65535 else np.uint32
            prim.indices = self.add_accessor(idx.astype(dtype), target=ELEMENT_ARRAY_BUFFER)
        if material is not None:
            prim.material = material
        return prim

    # ------------------------------------------------------------------ output
    def _finish(self, *, embed: bool,
                stem: str) -> tuple[gl.GLTF2, list[bytes | memoryview], int, dict[str, bytes]]:
        # A shallow copy with fresh lists of what is changed here: the packer's own
        # document stays as it was, so glb() and gltf_files() can both be called.
        doc = copy.copy(self.doc)
        doc.bufferViews = JsonList(self.doc.bufferViews)
        doc.images = [copy.copy(im) for im in self.doc.images]
        blobs = list(self._blobs)
        size = self._size
        files: dict[str, bytes] = {}
        for index, png, name in self._image_bytes():
            img = doc.images[index]
            if embed:
                blobs.append(b"\0" * _pad(size))
                size += _pad(size)
                doc.bufferViews.append(gl.BufferView(buffer=0, byteOffset=size,
                                                     byteLength=len(png)))
                blobs.append(png)
                size += len(png)
                img.bufferView = len(doc.bufferViews) - 1
            else:
                fname = side_name(f"{stem}_{name}", png, ".png")
                img.uri = quote(fname)
                img.mimeType = None
                files[fname] = png
        blobs.append(b"\0" * _pad(size))
        size += _pad(size)
        # The binary stays a list of pieces: joined once, into the final file, so a large
        # export holds its bytes twice at most, not four times.
        if size:
            buf = gl.Buffer(byteLength=size)
            if not embed:
                data = b"".join(blobs)
                fname = side_name(stem, data, ".bin")
                buf.uri = quote(fname)
                files[fname] = data
            doc.buffers = [buf]
        return doc, blobs, size, files

    @staticmethod
    def _json(doc: gl.GLTF2) -> bytes:
        return b"".join(GltfPacker._json_parts(doc))

    @staticmethod
    def _json_parts(doc: gl.GLTF2) -> list[bytes]:
        # pygltflib's own to_json walks every object through dataclasses_json, about
        # 1 s per 10^5 objects; this walk writes the same JSON (None and empty entries
        # left out) several times faster. JsonLists' text is spliced in after json.dumps
        # of the rest, in place of the tokens that stand for it: the pieces are left
        # apart (each encoded once), to be joined once with the rest of the file.
        raw: list[str] = []
        pieces = _RAW_FOUND.split(_dumps(_plain(doc, raw)))
        if pieces[1::2] != [str(k) for k in range(len(raw))]:
            raise ExportError("a document string looks like leafwind's JSON list token")
        out = []
        for k, text in enumerate(pieces):
            if k % 2:
                out += [b"[", raw[k // 2].encode("utf-8"), b"]"]
            elif text:
                out.append(text.encode("utf-8"))
        return out

    def glb(self) -> bytes:
        """The whole document as one binary glTF (``.glb``)."""
        return b"".join(self.glb_parts())

    def glb_parts(self) -> list[Any]:
        """The ``.glb``'s bytes as consecutive pieces (bytes-like), to be written one
        after another (``file.writelines``) without joining them into one copy first."""
        doc, blobs, size, _ = self._finish(embed=True, stem="")
        js = self._json_parts(doc)
        n_js = sum(len(b) for b in js)
        pad = _pad(n_js)  # spaces; the JSON stays in pieces, joined once with the rest
        parts = [b"", struct.pack("<II", n_js + pad, _CHUNK_JSON), *js, b" " * pad]
        if size:
            parts += [struct.pack("<II", size, _CHUNK_BIN), *blobs]
        total = 12 + sum(len(b) for b in parts)
        if total > GLB_MAX_BYTES:  # the header's length is a uint32
            raise ExportError(f"a .glb holds at most {GLB_MAX_BYTES:,} bytes (its length is "
                              f"32-bit), this one would be {total:,}: export .gltf (with a "
                              f".bin beside it) or keep fewer keys", param="output")
        parts[0] = struct.pack("<III", _GLB_MAGIC, 2, total)
        return parts

    def gltf_files(self, stem: str) -> dict[str, bytes]:
        """``{file name: bytes}``: ``stem.gltf`` (JSON) last, first the buffer
        ``stem.HASH.bin`` and the images ``stem_NAME.HASH.png`` (:func:`side_name`)."""
        if not stem or "/" in stem or "\\" in stem:
            raise ExportError(f"file stem must be a plain file name, got {stem!r}")
        doc, _, _, files = self._finish(embed=False, stem=stem)
        files[f"{stem}.gltf"] = self._json(doc)
        return files

    def info(self) -> dict[str, Any]:
        """Counts, for reports: nodes, meshes, accessors, animation channels, bytes."""
        return {"nodes": len(self.doc.nodes), "meshes": len(self.doc.meshes),
                "accessors": len(self.doc.accessors),
                "channels": sum(len(a.channels) for a in self.doc.animations),
                "bytes": self._size + sum(len(p) for _, p, _ in self._image_bytes())}


def _checked_png(png: bytes, name: str) -> bytes:
    if not bytes(png[:8]) == b"\x89PNG\r\n\x1a\n":
        raise ExportError(f"image {name!r} is not PNG data")
    return bytes(png)


def side_name(base: str, data: bytes, suffix: str) -> str:
    """``BASE.HASH.SUFFIX``: the name of a file beside a ``.gltf``, HASH the first
    :data:`HASH_DIGITS` hex digits of SHA-256 of ``data``."""
    return f"{base}.{hashlib.sha256(data).hexdigest()[:HASH_DIGITS]}{suffix}"


def side_name_pattern(names: list[str] | tuple[str, ...]) -> re.Pattern[str]:
    """The names of every version of the side files ``names`` (:func:`side_name`
    names): the same base and suffix, any hash. Another export's never match: ``x.gltf``'s
    image ``x_leaf.HASH.png`` and ``x_leaf.gltf``'s buffer ``x_leaf.HASH.bin`` differ."""
    h = re.compile(rf"\.[0-9a-f]{{{HASH_DIGITS}}}(?=\.[^.]*$)")
    parts = []
    for n in names:
        m = h.search(n)
        if m is None:
            raise ExportError(f"not a side file name: {n!r}")
        parts.append(re.escape(n[:m.start()]) + rf"\.[0-9a-f]{{{HASH_DIGITS}}}"
                     + re.escape(n[m.end():]))
    return re.compile("|".join(f"(?:{p})" for p in parts))


def remove_old_sides(folder: Path, names: list[str]) -> None:
    """Remove the earlier versions of the side files ``names`` in ``folder`` (same base,
    another hash): no .gltf (or .usd) of this name refers to them now. Runs under the set's lock,
    so a concurrent export's files are either not in place yet or already replaced."""
    pattern = side_name_pattern(names)
    keep = set(names)
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for e in entries:
        if e.name not in keep and pattern.fullmatch(e.name) and e.is_file(follow_symlinks=False):
            try:
                os.unlink(e.path)
            except OSError:
                pass  # left over, harmless: named by no .gltf
