"""Input files checked before they are read: suffix, kind of file, size, image pixels.

An outline file, a photo or a texture named on the command line or in a scene passes
:func:`check_input_file` before a byte is read: a wrong suffix, something that is not a
regular file (``/dev/zero``, a FIFO, a folder) and a file over its size limit are refused
with one line. Images are opened lazily (:func:`open_image`): the header gives the size,
and more pixels than :data:`~leafwind._budget.IMAGE_MAX_PIXELS` are refused before any
decoding, Pillow's own decompression-bomb check included, as the same error.
:func:`load_rgba` decodes and downscales to a working size, so a camera's full-size photo
costs a bounded amount of memory. The limits are in :mod:`leafwind._budget`.
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind._budget import (
    IMAGE_DECODE_BYTES_PER_PIXEL,
    IMAGE_MAX_BYTES,
    IMAGE_MAX_PIXELS,
    OUTLINE_MAX_BYTES,
    PHOTO_BYTES_PER_PIXEL,
    PHOTO_WORKING_SIDE,
    TEXTURE_FILE_BYTES_PER_PIXEL,
    TEXTURE_MAX_SIDE,
    TREE_PRESET_MAX_BYTES,
    MiB,
    Part,
    format_bytes,
)
from leafwind.errors import LeafwindError

__all__ = ["IMAGE_SUFFIXES", "OUTLINE_SUFFIXES", "check_input_file", "image_part",
           "image_size", "load_rgba", "open_image", "read_input_text"]

#: What an outline file may end in.
OUTLINE_SUFFIXES = (".csv", ".txt", ".tsv", ".json", ".svg")
#: What an image file may end in, and the Pillow formats read for them.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".bmp")
_IMAGE_FORMATS = ("PNG", "JPEG", "TIFF", "WEBP", "BMP")

_KINDS = {
    "outline": (OUTLINE_SUFFIXES, OUTLINE_MAX_BYTES, "outline file"),
    "image": (IMAGE_SUFFIXES, IMAGE_MAX_BYTES, "image"),
    "tree": ((".toml",), TREE_PRESET_MAX_BYTES, "tree preset file"),
}


def _what_is(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (pipe)"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"  # pragma: no cover - every other kind is listed


def check_input_file(path: str | os.PathLike[str], kind: str, *, param: str = "path",
                     error: type[LeafwindError] = LeafwindError) -> Path:
    """Check, reading nothing, that ``path`` is a ``kind`` file we may read; return it.

    ``kind`` is ``"outline"`` (.csv, .txt, .tsv, .json, .svg; at most
    :data:`~leafwind._budget.OUTLINE_MAX_BYTES`) or ``"image"`` (.png, .jpg, .jpeg,
    .tif, .tiff, .webp, .bmp; at most :data:`~leafwind._budget.IMAGE_MAX_BYTES`). In
    this order: the suffix, that the file exists, that it is a regular file (after
    symbolic links), its size. Raises ``error`` with ``param`` and the path as fields.
    """
    suffixes, max_bytes, what = _KINDS[kind]
    p = Path(path)
    shown = os.fspath(path)
    if p.suffix.lower() not in suffixes:
        ends = suffixes[0] if len(suffixes) == 1 else (
            f"{', '.join(suffixes[:-1])} or {suffixes[-1]}")
        raise error(f"{what} {shown!r} must end in {ends}", param=param, value=shown)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise error(f"cannot read {what} {shown!r}: no such file", param=param,
                    value=shown) from None
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise error(f"cannot read {what} {shown!r}: {reason}", param=param,
                    value=shown) from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} {shown!r} must be a regular file, got {_what_is(st.st_mode)}",
                    param=param, value=shown)
    if st.st_size > max_bytes:
        raise error(f"{what} {shown!r} is {format_bytes(st.st_size)}, over the limit of "
                    f"{format_bytes(max_bytes)}", param=param, value=shown)
    return p


def read_input_text(path: str | os.PathLike[str], kind: str = "outline", *,
                    param: str = "path", error: type[LeafwindError] = LeafwindError) -> str:
    """The UTF-8 text of a checked input file, read to at most its size limit (a file
    that grows while it is read, or that says it is empty as ``/proc`` files do, cannot
    make the read unbounded)."""
    p = check_input_file(path, kind, param=param, error=error)
    _, max_bytes, what = _KINDS[kind]
    shown = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {shown!r}: {exc.strerror or exc}", param=param,
                    value=shown) from None
    if len(data) > max_bytes:
        raise error(f"{what} {shown!r} is over the limit of {format_bytes(max_bytes)}",
                    param=param, value=shown)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {shown!r} is not UTF-8 text (byte {exc.start})", param=param,
                    value=shown) from None


# ----------------------------------------------------------------------------- images
def _too_many(shown: str, w: int | None, h: int | None, param: str,
              error: type[LeafwindError]) -> LeafwindError:
    if w and h:
        size = f"{w}×{h} = {w * h:,} pixels"
    else:  # Pillow refused it from the header: more than twice its MAX_IMAGE_PIXELS
        from PIL import Image

        size = (f"more than {2 * int(Image.MAX_IMAGE_PIXELS or 0):,} pixels (Pillow's "
                f"decompression-bomb limit)")
    return error(f"image {shown!r} has {size}, over the limit of {IMAGE_MAX_PIXELS:,} "
                 f"pixels", param=param, value=shown)


@contextlib.contextmanager
def open_image(path: str | os.PathLike[str], *, param: str = "path",
               error: type[LeafwindError] = LeafwindError) -> Iterator[Any]:
    """A checked image file, opened by Pillow without decoding its pixels.

    The file passes :func:`check_input_file`; then the header's size must be at most
    :data:`~leafwind._budget.IMAGE_MAX_PIXELS`. Pillow's ``DecompressionBombError``
    becomes the same error (its warning is ours to give, so it is not shown). Decoding
    errors inside the block are left to the caller.
    """
    from PIL import Image, UnidentifiedImageError

    p = check_input_file(path, "image", param=param, error=error)
    shown = os.fspath(path)
    Image.init()  # registers every plugin, so that ``formats`` may name them
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(p, formats=_IMAGE_FORMATS)
    except Image.DecompressionBombError:
        raise _too_many(shown, None, None, param, error) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise error(f"cannot read image {shown!r}: {exc}", param=param, value=shown) from None
    with im:
        w, h = im.size
        if w * h > IMAGE_MAX_PIXELS:
            raise _too_many(shown, w, h, param, error)
        if w < 1 or h < 1:
            raise error(f"image {shown!r} is empty ({w}×{h})", param=param, value=shown)
        yield im


def image_size(path: str | os.PathLike[str], *, param: str = "path",
               error: type[LeafwindError] = LeafwindError) -> tuple[int, int]:
    """(width, height) from the header of a checked image (:func:`open_image`)."""
    with open_image(path, param=param, error=error) as im:
        return int(im.size[0]), int(im.size[1])


def image_part(path: str | os.PathLike[str], key: str, *, photo: bool) -> Part | None:
    """The memory of reading an image file, from its header: decoding it, then tracing it
    at the working size (``photo``) or keeping it as a texture (at most
    :data:`~leafwind._budget.TEXTURE_MAX_SIDE`). None for a file that cannot be read:
    its reader says why."""
    try:
        w, h = image_size(path)
    except LeafwindError:
        return None
    side, per_px = ((PHOTO_WORKING_SIDE, PHOTO_BYTES_PER_PIXEL) if photo
                    else (TEXTURE_MAX_SIDE, TEXTURE_FILE_BYTES_PER_PIXEL))
    f = max(1, math.ceil(max(w, h) / side))
    sw, sh = -(-w // f), -(-h // f)
    # No setting lowers it but a smaller file: the refusal says to raise the budget.
    return Part(f"{key} {w}×{h}", w * h * IMAGE_DECODE_BYTES_PER_PIXEL + sw * sh * per_px)


def _reduced_rgba(im: Any, k: int) -> Any:
    """``im`` as RGBA reduced by ``k`` (a box filter), converted a band of rows at a time
    so that no full-size RGBA copy is made beside the decoded image."""
    from PIL import Image

    if k == 1:
        return im if im.mode == "RGBA" else im.convert("RGBA")
    w, h = im.size
    band = k * max(1, (4 * MiB) // max(1, 4 * w * k))  # rows per band: a few MiB of RGBA
    out = Image.new("RGBA", (-(-w // k), -(-h // k)))
    for y in range(0, h, band):
        part = im.crop((0, y, w, min(h, y + band)))
        part = part if part.mode == "RGBA" else part.convert("RGBA")
        out.paste(part.reduce(k), (0, y // k))
    return out


def load_rgba(path: str | os.PathLike[str], *, max_side: int | None = None,
              param: str = "path",
              error: type[LeafwindError] = LeafwindError) -> tuple[NDArray[np.uint8], int]:
    """A checked image as RGBA uint8 ``(H, W, 4)``, at most ``max_side`` pixels on its
    longer side, and the whole factor ``f`` it was reduced by (a returned pixel covers
    ``f × f`` source pixels: source coordinates are ``f`` times the returned ones; 1 when
    it fits).

    The reduction is a box filter by a whole factor (``f`` source pixels per pixel, the
    last row and column averaged from what is left): a JPEG is decoded at the reduced
    scale directly (``Image.draft``), so a large photo never exists at full size there.
    """
    from PIL import Image

    shown = os.fspath(path)
    with open_image(path, param=param, error=error) as im:
        try:
            w, h = im.size
            f = 1 if max_side is None else max(1, math.ceil(max(w, h) / max_side))
            draft = 1
            if f > 1 and im.format in ("JPEG", "MPO"):
                mode = "RGB" if im.mode not in ("L", "CMYK") else im.mode
                im.draft(mode, (max(1, w // f), max(1, h // f)))
                draft = max(1, round(w / im.size[0]))
            im.load()
            k = max(1, f // draft)
            rgba = _reduced_rgba(im, k)
            while max(rgba.size) > (max_side or max(rgba.size)):  # a draft that fell short
                rgba = rgba.reduce(2)
                k *= 2
            arr = np.asarray(rgba, dtype=np.uint8).copy()
        except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
            raise error(f"cannot read image {shown!r}: {exc}", param=param,
                        value=shown) from None
    return arr, draft * k
