"""The one writer that puts leafwind's outputs on disk, atomically.

Exporters build bytes (or arrays); this module writes them to a temporary file in the
target's folder and renames it over the target only when the write has finished, so an
interrupted or failed write never leaves a half file where a good one stood. Files that
belong together (a ``.gltf`` and its buffer, a video and its poster, an array and its
plot) are put in place as one :class:`FileSet`: all of them, or none.

Temporary names are ``.NAME.TAG-PID-RANDOM`` plus a suffix, beside the target ``NAME``:
``PID`` is the process writing it and ``TAG`` names this host and PID namespace. A later
write of the same target removes the temporaries of that target whose process is gone
(SIGKILL, a power cut), and no other file (:func:`remove_stale`).
"""

from __future__ import annotations

import contextlib
import errno
import functools
import hashlib
import os
import re
import secrets
import shutil
import socket
import stat
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from leafwind import _signals
from leafwind.errors import ExportError, LeafwindError

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["FileSet", "atomic_path", "check_outputs", "check_writable", "remove_stale",
           "temp_folder", "write_bytes_atomic", "write_files_atomic"]

#: A process whose start is this many seconds after a temporary's last change cannot be
#: the one that wrote it (the PID was reused): /proc's boot time has whole seconds.
_START_SLACK = 2.0


# ------------------------------------------------------------------ temporary names
@functools.lru_cache(maxsize=1)
def _host_tag() -> str:
    """Six hex digits naming this host and PID namespace: a PID means something only
    there, so temporaries from another machine (a shared folder) or container are never
    judged by our process table."""
    try:
        ns = os.readlink("/proc/self/ns/pid")
    except OSError:
        ns = ""
    return hashlib.sha256(f"{socket.gethostname()}\0{ns}".encode()).hexdigest()[:6]


def _temp_name(target: Path, suffix: str) -> str:
    return f".{target.name}.{_host_tag()}-{os.getpid()}-{secrets.token_hex(4)}{suffix}"


def _stale_pattern(target: Path) -> re.Pattern[str]:
    return re.compile(re.escape(f".{target.name}.{_host_tag()}-") + r"(\d+)-[0-9a-f]{8}"
                      r"(\.[^/]*)?")


def _started(pid: int) -> float | None:
    """When process ``pid`` started (seconds since the epoch), where /proc says."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        ticks = int(fields[19])  # field 22, starttime, in clock ticks since boot
        with open("/proc/stat") as fh:
            boot = next(int(line.split()[1]) for line in fh if line.startswith("btime "))
        return boot + ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def _owner_alive(pid: int, changed: float) -> bool:
    """Whether process ``pid`` may still be writing a temporary last changed at
    ``changed``: it runs, and (where /proc tells) it started before that change. (Our
    own PID too: a process that had it before us may have left the file.)"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        pass  # EPERM: it runs, as another user
    started = _started(pid)
    return started is None or started <= changed + _START_SLACK


def remove_stale(target: str | os.PathLike[str],
                 folders: Iterable[str | os.PathLike[str]] | None = None) -> list[Path]:
    """Remove the temporaries a killed writer of ``target`` left; return what went.

    Looks in ``folders`` (default: the target's folder) for names this module gives
    ``target``'s temporaries (``.NAME.TAG-PID-RANDOM...``, with this host's ``TAG``),
    and removes those whose process no longer runs, or runs but started after the
    temporary last changed (its PID was reused). A PID is exact where an age threshold
    would have to guess how long a render may take; anything else (other names, other
    hosts' temporaries, a live writer's) is left alone.
    """
    t = Path(target)
    pattern = _stale_pattern(t)
    removed = []
    for folder in folders if folders is not None else (t.parent if str(t.parent) else ".",):
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for entry in entries:
            m = pattern.fullmatch(entry.name)
            if m is None:
                continue
            try:
                st = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            if _owner_alive(int(m.group(1)), st.st_mtime):
                continue
            with contextlib.suppress(OSError):
                if stat.S_ISDIR(st.st_mode):
                    shutil.rmtree(entry.path)
                elif stat.S_ISREG(st.st_mode):
                    os.unlink(entry.path)
                else:
                    continue
                removed.append(Path(entry.path))
    return removed


def _create_temp(target: Path, suffix: str, *, folder: Path | None = None,
                 directory: bool = False) -> Path:
    where = target.parent if folder is None else folder
    remove_stale(target, [where])
    for _ in range(100):
        tmp = where / _temp_name(target, suffix)
        try:
            if directory:
                os.mkdir(tmp, 0o700)
            else:
                # 0666 − umask: the mode a finished output has.
                os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(tmp))


def temp_folder(target: str | os.PathLike[str], where: str | os.PathLike[str]) -> Path:
    """A new, empty temporary folder for ``target``'s files, in ``where``.

    Stale temporaries of ``target`` in ``where`` and in the target's folder (see
    :func:`remove_stale`) are removed first. The caller removes the folder.
    """
    t, w = Path(target), Path(where)
    if w != t.parent:
        remove_stale(t, [t.parent])
    return _create_temp(t, ".tmp", folder=w, directory=True)


# ------------------------------------------------------------------ checks
def replace_folder(folder: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Rename the finished ``folder`` onto ``target`` (both on one file system): an
    earlier ``target`` folder is moved aside first, put back if the rename fails, and
    removed once the new one is in place. A file or a link at ``target`` is refused
    (:class:`OSError`): only a folder is replaced by a folder."""
    folder, target = Path(folder), Path(target)
    old = None
    if target.exists() or target.is_symlink():
        if not target.is_dir() or target.is_symlink():
            raise OSError(f"{str(target)!r} is in the way: not a folder")
        old = folder.with_name(folder.name + ".old")
        os.replace(target, old)
    try:
        os.replace(folder, target)
    except BaseException:
        if old is not None:
            with contextlib.suppress(OSError):
                os.replace(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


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

    if "\0" in os.fspath(target):  # Path.is_dir() says False; os.open() a bare ValueError
        fail("the name has a NUL byte")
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
        probe = folder / _temp_name(target, ".probe")
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except OSError as exc:
        fail(_reason(exc))
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return target


def check_outputs(*paths: str | os.PathLike[str] | None,
                  error: type[LeafwindError] = ExportError) -> list[Path]:
    """:func:`check_writable` for each of a command's outputs (None: not asked for), and
    no two the same file; run it before the work. Returns the paths given."""
    seen: dict[str, Path] = {}
    out = []
    for p in paths:
        if p is None:
            continue
        target = check_writable(p, error=error)
        key = os.path.normcase(os.path.realpath(target))
        if key in seen:
            raise error(f"two outputs would be the same file: {str(seen[key])!r} and "
                        f"{str(target)!r}")
        seen[key] = target
        out.append(target)
    return out


# ------------------------------------------------------------------ writing
@contextlib.contextmanager
def _folders_locked(folders: Iterable[Path]) -> Iterator[None]:
    """An exclusive ``flock`` on each folder, in a fixed order, for the renames of a set:
    two leafwind processes writing the same names put their sets in place one after the
    other, never interleaved. Where a file system has no locks, the renames go on."""
    fds = []
    try:
        for f in sorted({os.path.abspath(f) for f in folders}):
            try:
                fd = os.open(f, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            except OSError:
                continue
            fds.append(fd)
            if fcntl is not None:
                with contextlib.suppress(OSError):
                    fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds:
            os.close(fd)  # releases the lock


def _sync_folders(folders: Iterable[Path]) -> None:
    """fsync the folders, so the renames survive a power cut (best effort)."""
    for f in {os.path.abspath(f) for f in folders}:
        with contextlib.suppress(OSError):
            fd = os.open(f, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


class FileSet:
    """Temporary files for several targets, renamed into place together on success.

    ``add(target)`` returns a new temporary path beside ``target`` (its missing folders
    are created); fill it. Leaving the ``with`` block normally renames every temporary
    onto its target, the first added last (the main file: its presence means the set is
    complete), with SIGINT, SIGTERM and SIGHUP held back and the folders locked against
    other leafwind writers meanwhile; then ``finish()`` runs, still locked. If a rename
    fails, the targets already replaced get their old files back (kept as hard links
    until the set is in place) and new ones are removed. Leaving with an exception
    removes the temporaries (and the folders ``add`` created) and touches no target.
    An ``OSError`` from ``add`` or the renames is raised as ``error``, ``cannot write
    'TARGET': REASON``.
    """

    def __init__(self, *, error: type[LeafwindError] = ExportError,
                 finish: Callable[[], None] | None = None) -> None:
        self.error = error
        self.finish = finish
        self._entries: list[tuple[Path, Path]] = []
        self._made: list[Path] = []

    def __enter__(self) -> FileSet:
        return self

    def add(self, path: str | os.PathLike[str], *, suffix: str | None = None) -> Path:
        """A temporary path for ``path``; ``suffix`` (default: the target's own, so tools
        that pick a format from the name still see it) ends its name."""
        target = Path(path)
        key = os.path.abspath(target)
        if any(os.path.abspath(t) == key for t, _ in self._entries):
            raise self.error(f"two outputs would be the same file: {str(target)!r}")
        try:
            self._make_parents(target.parent)
            tmp = _create_temp(target, target.suffix if suffix is None else suffix)
        except OSError as exc:
            raise self.error(f"cannot write {str(target)!r}: {_reason(exc)}") from None
        self._entries.append((target, tmp))
        return tmp

    def _make_parents(self, folder: Path) -> None:
        missing = []
        while str(folder) and not folder.exists() and folder != folder.parent:
            missing.append(folder)
            folder = folder.parent
        for f in reversed(missing):
            f.mkdir()
            self._made.append(f)

    def discard(self) -> None:
        """Remove the temporaries and the folders :meth:`add` created; targets untouched."""
        for _, tmp in self._entries:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        for f in reversed(self._made):
            with contextlib.suppress(OSError):
                f.rmdir()
        self._entries, self._made = [], []

    def __exit__(self, kind: object, exc: object, tb: object) -> None:
        if kind is not None:
            self.discard()
            return
        try:
            self._commit()
        except BaseException:
            if self._entries:  # not a signal held back until after the renames
                self.discard()
            raise

    def _commit(self) -> None:
        folders = [t.parent for t, _ in self._entries]
        if not self._entries:
            return
        done: list[tuple[Path, Path | None, bool]] = []
        current: Path | None = None
        # Locked first: a Ctrl-C while waiting for another writer's renames still stops us
        # (nothing renamed yet); from here to the last rename, signals wait.
        with _folders_locked(folders), _signals.deferred():
            try:
                for target, tmp in reversed(self._entries):
                    current = target
                    existed = os.path.lexists(target)
                    backup = _backup(target) if existed else None
                    try:
                        os.replace(tmp, target)
                    except BaseException:
                        if backup is not None:
                            with contextlib.suppress(OSError):
                                os.unlink(backup)
                        raise
                    done.append((target, backup, existed))
                current = None
                if self.finish is not None:
                    self.finish()
            except BaseException as exc:
                for target, backup, existed in reversed(done):
                    with contextlib.suppress(OSError):
                        if backup is not None:
                            os.replace(backup, target)
                        elif not existed:
                            os.unlink(target)
                        # else: no link to restore from; the new file stays
                done = []
                if isinstance(exc, OSError):
                    where = current if current is not None else self._entries[0][0]
                    raise self.error(f"cannot write {str(where)!r}: {_reason(exc)}") from None
                raise
            finally:
                for _, backup, _ in done:
                    if backup is not None:
                        with contextlib.suppress(OSError):
                            os.unlink(backup)
            # In place: a signal held back by deferred() is raised after this.
            self._entries, self._made = [], []
        _sync_folders(folders)


def _backup(target: Path) -> Path | None:
    """A hard link to the file now at ``target`` (under a temporary name), so a set whose
    later rename fails can put it back; None where there is nothing or links fail."""
    try:
        if not stat.S_ISREG(os.lstat(target).st_mode):
            return None
        backup = target.parent / _temp_name(target, ".old")
        os.link(target, backup, follow_symlinks=False)
    except OSError:
        return None
    return backup


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    On any exception (KeyboardInterrupt and SIGTERM included) the temporary file is
    removed and ``path`` is left as it was. ``suffix`` defaults to the target's own
    suffix, so tools that pick a format from the file name (ffmpeg, Pillow, numpy) still
    see it. An ``OSError`` becomes ``ExportError("cannot write 'PATH': REASON")``.
    """
    target = check_writable(path)
    try:
        with FileSet() as files:
            yield files.add(target, suffix=suffix)
    except OSError as exc:
        raise ExportError(f"cannot write {str(path)!r}: {_reason(exc)}") from None


def _write(tmp: Path, data: bytes | list[Any]) -> None:
    with open(tmp, "wb") as fh:
        if isinstance(data, list):
            fh.writelines(data)
        else:
            fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def write_files_atomic(
    files: Mapping[str | os.PathLike[str], bytes | Callable[[Path], None]], *,
    error: type[LeafwindError] = ExportError, finish: Callable[[], None] | None = None,
) -> list[Path]:
    """Write several files as one set (a :class:`FileSet`): all of them, or none.

    Each value is the file's bytes, or a function that writes the file at the temporary
    path it is given (so a large file is streamed, never held in memory whole). The first
    key is the main file, renamed into place last; ``finish`` runs once every file is in
    place, under the set's lock. If anything fails, every target is as it was before. An
    ``OSError`` becomes ``error`` as ``cannot write 'PATH': REASON``. Returns the paths,
    in the order of ``files``.
    """
    order = [Path(p) for p in files]
    current = order[0]
    try:
        with FileSet(error=error, finish=finish) as fs:
            for p, data in zip(order, files.values(), strict=True):
                current = p
                tmp = fs.add(p)
                if callable(data):
                    data(tmp)
                else:
                    _write(tmp, data)
    except OSError as exc:
        raise error(f"cannot write {str(current)!r}: {_reason(exc)}") from None
    except ExportError as exc:
        if error is ExportError:
            raise
        raise error(str(exc)) from None
    return order


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes | list[Any]) -> Path:
    """Write ``data`` (bytes, or a list of bytes-like pieces written one after another)
    to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        _write(tmp, data)
    return Path(path)
