"""The one writer that puts leafwind's outputs on disk, atomically.

Exporters build bytes (or arrays); this module writes them to a temporary file in the
target's folder and renames it over the target only when the write has finished, so an
interrupted or failed write never leaves a half file where a good one stood.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from leafwind.errors import ExportError

__all__ = ["atomic_path", "check_writable", "write_bytes_atomic"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and
    ``path`` is left as it was. ``suffix`` defaults to the target's own suffix, so tools
    that pick a format from the file name (ffmpeg, Pillow, numpy) still see it.
    """
    target = check_writable(path)
    try:
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=target.suffix if suffix is None else suffix,
            dir=target.parent,
        )
    except OSError as exc:
        raise ExportError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if tmp.is_file():
            # mkstemp creates 0600; a finished output gets the usual mode (0666 − umask).
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise ExportError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
        raise


def check_writable(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path if a file can be written there, else an ExportError saying why.

    Missing parent folders are created (as ``mkdir -p`` would, and as the README says);
    the folder must be writable and the path must not be an existing folder.
    """
    target = Path(path)
    folder = target.parent
    if target.is_dir():
        raise ExportError(f"cannot write {str(path)!r}: it is a folder, expected a file path")
    if not folder.exists():
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ExportError(f"cannot write {str(path)!r}: cannot create folder "
                              f"{str(folder)!r}: {exc.strerror or exc}") from None
    if not folder.is_dir():
        raise ExportError(f"cannot write {str(path)!r}: {str(folder)!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ExportError(f"cannot write {str(path)!r}: folder {str(folder)!r} is not writable")
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)
