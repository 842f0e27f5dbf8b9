"""The one writer that puts leafwind's outputs on disk, atomically.

Exporters build bytes (or arrays); this module writes them to a temporary file in the
target's folder and renames it over the target only when the write has finished, so an
interrupted or failed write never leaves a half file where a good one stood.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from leafwind.errors import ExportError, LeafwindError

__all__ = ["atomic_path", "check_writable", "write_bytes_atomic", "write_files_atomic"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and
    ``path`` is left as it was. ``suffix`` defaults to the target's own suffix, so tools
    that pick a format from the file name (ffmpeg, Pillow, numpy) still see it.
    """
    target = check_writable(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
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


def check_writable(
    path: str | os.PathLike[str], *, error: type[LeafwindError] = ExportError,
    shown: str | os.PathLike[str] | None = None,
) -> Path:
    """Check, before any work, that a file can be written at ``path``; return it.

    The path must not be a folder, and its nearest existing folder must take a new file
    (probed with a temporary file that is removed at once, so a read-only mount, a parent
    that is a file or ``/proc`` all fail here with the OS's words). Creates nothing:
    missing folders are made only when the file is written. Raises ``error`` as
    ``cannot write 'PATH': REASON`` (``shown`` replaces PATH, e.g. with the folder a
    user named when the file is one inside it).
    """
    target = Path(path)

    def fail(reason: str) -> None:
        raise error(f"cannot write {os.fspath(shown if shown is not None else target)!r}: "
                    f"{reason}")

    if target.is_dir():
        fail(os.strerror(errno.EISDIR))
    folder = target.parent if str(target.parent) else Path(".")
    while not folder.exists():
        if folder == folder.parent:
            break
        folder = folder.parent
    if not folder.is_dir():
        fail(f"{str(folder)!r} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".leafwind-probe-", dir=folder)
    except OSError as exc:
        fail(exc.strerror or type(exc).__name__)
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return target


def write_files_atomic(
    files: dict[Path, bytes], *, error: type[LeafwindError] = ExportError
) -> list[Path]:
    """Write several files as one set: all of them, or none.

    Each file goes to a temporary file beside it; only when every one is written are they
    renamed into place, the first key last (the main file: its presence means the set is
    complete). If anything fails, the temporary files are removed and so are the files
    this call had already put in place that did not exist before; files that were there
    before are never removed. An ``OSError`` becomes ``error`` as
    ``cannot write 'PATH': REASON``.
    """
    order = list(files)
    existed = {p: os.path.lexists(p) for p in order}
    current = order[0]
    try:
        with contextlib.ExitStack() as stack:
            # Entered first, renamed last (ExitStack unwinds in reverse).
            tmps = []
            for p in order:
                current = p
                tmps.append(stack.enter_context(atomic_path(p)))
            for p, tmp in zip(order, tmps, strict=True):
                current = p
                with open(tmp, "wb") as fh:
                    fh.write(files[p])
                    fh.flush()
                    os.fsync(fh.fileno())
            current = order[-1]
    except BaseException as exc:
        for p in order:
            if not existed[p] and os.path.isfile(p):
                with contextlib.suppress(OSError):
                    os.unlink(p)
        if isinstance(exc, OSError):
            raise error(f"cannot write {str(current)!r}: "
                        f"{exc.strerror or type(exc).__name__}") from None
        if isinstance(exc, ExportError) and error is not ExportError:
            raise error(str(exc)) from None
        raise
    return order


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
