"""Frames to files: MP4 (libx264), GIF or a folder of PNGs, streamed and atomic.

Frames arrive one at a time (``(H, W, 3)`` uint8) and go straight to the encoder, so
memory stays flat however long the video. A video is written under a temporary name
beside the target and renamed at the end (:func:`leafwind._io.atomic_path`); PNG frames
are written into a temporary folder and moved into the target folder at the end. An
interrupted or failed render leaves no partial file and the previous output untouched.
No OpenGL here: this module takes arrays.

Which output a path names (:func:`output_format`):

- ``*.mp4`` (``.m4v``, ``.mov``) or ``*.gif``: a video file; an existing folder of that
  name is an error;
- a path ending in ``/``, or an existing folder without a video suffix: a folder of
  ``frame_00000.png``, ... (created if missing);
- anything else (``out``, ``x.avi``) is an error.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import re
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from leafwind._io import FileSet, atomic_path, check_writable, temp_folder
from leafwind.errors import ExportError

__all__ = ["FORMATS", "QUALITY_CRF", "FrameSink", "check_output", "check_output_file",
           "frames_folder", "open_sink", "output_format"]

FORMATS = ("mp4", "gif", "frames")
QUALITY_CRF = {"draft": 28, "normal": 20, "high": 16}
_VIDEO_SUFFIXES = {".mp4": "mp4", ".m4v": "mp4", ".mov": "mp4", ".gif": "gif"}
#: The names leafwind writes into a frames folder; nothing else there is touched.
_FRAME_NAME = re.compile(r"frame_(\d{5,})\.png")


def _cannot(path: str | os.PathLike[str], reason: str) -> ExportError:
    return ExportError(f"cannot write {os.fspath(path)!r}: {reason}")


def _os_reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def output_format(path: str | os.PathLike[str]) -> str:
    """``"mp4"``, ``"gif"`` or ``"frames"`` for an output path (see the module docstring).

    Raises :class:`~leafwind.errors.ExportError` for a video name that is an existing
    folder, and for a name that is neither a video nor a folder (``out``, ``x.avi``).
    """
    text = os.fspath(path)
    p = Path(text)
    fmt = _VIDEO_SUFFIXES.get(p.suffix.lower())
    if fmt is not None and not text.endswith(("/", os.sep)):
        if p.is_dir():
            raise _cannot(text, "it is a folder; a video output needs a file name")
        return fmt
    if text.endswith(("/", os.sep)) or p.is_dir():
        return "frames"
    if p.suffix == "" and not p.exists():
        raise ExportError(param="output", value=text,
                          allowed="a video (out.mp4, out.gif) or a folder for PNG frames "
                                  "ending in / (frames/)")
    hint = None
    if p.suffix.lower() in (".png", ".jpg", ".jpeg"):
        hint = ("for one still image, render a video and add --poster "
                f"{p.name}, or give a folder (frames/) for every frame as PNG")
    raise ExportError(param="output", value=text,
                      allowed="a .mp4 or .gif file, or a folder for PNG frames (frames/)",
                      hint=hint)


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """Check, writing nothing, that a file can be written at ``path``; return it."""
    p = Path(path)
    if p.exists() and not p.is_dir() and not p.is_file():
        raise _cannot(path, "not a regular file")
    return check_writable(path)


def check_output(path: str | os.PathLike[str]) -> str:
    """Check, writing nothing, that ``path`` can take this output; return its format.

    Run it before any work, so that a bad path fails at once and not after the render.
    """
    fmt = output_format(path)
    if fmt != "frames":
        check_output_file(path)
        return fmt
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise _cannot(path, "it is a file; a folder for PNG frames was asked for")
    # The folder (or its nearest existing parent) must take new files.
    check_writable(p / "frame_00000.png", shown=path)
    return fmt


class FrameSink:
    """Receives frames; closed by :func:`open_sink`'s context manager.

    ``count`` is the number of frames received. Once the sink has closed, ``frames``,
    ``size`` and ``fps`` describe the file as written (a GIF is scaled down and its frame
    rate capped, so these differ from what was sent).
    """

    def __init__(self, write: Any, size: tuple[int, int], fps: float) -> None:
        self._write = write
        self.count = 0
        self.frames = 0
        self.size = (int(size[0]), int(size[1]))
        self.fps = float(fps)

    def write(self, frame: np.ndarray) -> None:
        self._write(frame)
        self.count += 1


def _yield_on_wakeup() -> None:
    """Put the calling thread, and any process it starts, in ``SCHED_BATCH`` (Linux).

    A batch thread keeps its full share of the CPU (same weight as any other, so a busy
    machine never starves the encoder) but does not preempt others when it wakes up:
    when the renderer itself runs on the CPU (llvmpipe), its threads run on when the
    encoder wakes, instead of a frame waiting for a rasteriser thread the encoder had
    preempted. On 2 cores with llvmpipe that took the demo job from 1.19 to 1.10 times
    the render alone (medians of six interleaved rounds; ``bench_render``'s ``demo_job``
    row keeps measuring it). The policy is per thread and inherited by a child
    process and its threads, so the thread that starts ffmpeg sets it on itself first.
    Elsewhere, or where the call is refused, nothing changes.
    """
    setter = getattr(os, "sched_setscheduler", None)
    batch = getattr(os, "SCHED_BATCH", None)
    if setter is None or batch is None:
        return
    with contextlib.suppress(OSError):
        setter(0, batch, os.sched_param(0))


class _Threaded:
    """Feed a blocking writer from a thread, so rendering and encoding overlap.

    ``start()`` (which may start the encoder process) runs first in that thread, after
    the thread has lowered its wake-up priority (:func:`_yield_on_wakeup`), so the
    encoder inherits it; its exception, if any, is raised here in the caller's thread.
    """

    def __init__(self, write: Any, start: Any = None, depth: int = 3) -> None:
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._write = write
        self._start = start
        self._error: BaseException | None = None
        self._start_error: BaseException | None = None
        self._ready = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        try:
            self._t.start()
            self._ready.wait()
        except BaseException:
            # Ctrl-C while the encoder starts: let the start finish (through any further
            # Ctrl-C: it takes milliseconds), so the caller can stop what it started,
            # then stop the thread.
            while self._t.ident is not None and not self._ready.is_set():
                with contextlib.suppress(BaseException):
                    self._ready.wait()
            self._q.put(None)
            raise
        if self._start_error is not None:
            self._t.join()
            raise self._start_error

    def _run(self) -> None:
        try:
            _yield_on_wakeup()
            if self._start is not None:
                self._start()
        except BaseException as exc:  # raised in __init__
            self._start_error = exc
            return
        finally:
            self._ready.set()
        while True:
            item = self._q.get()
            if item is None:
                return
            if self._error is None:
                try:
                    self._write(item)
                except BaseException as exc:  # surfaced in put()/join()
                    self._error = exc

    def put(self, frame: np.ndarray) -> None:
        if self._error is not None:
            raise ExportError(f"encoder failed: {self._error}")
        self._q.put(np.ascontiguousarray(frame))

    def join(self) -> None:
        self._q.put(None)
        self._t.join()
        if self._error is not None:
            raise ExportError(f"encoder failed: {self._error}")


def _check_frame(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    f = np.asarray(frame)
    if f.shape != (size[1], size[0], 3) or f.dtype != np.uint8:
        raise ExportError(f"frame must be uint8 of shape {(size[1], size[0], 3)}, got "
                          f"{f.dtype} {f.shape}")
    return f


@contextlib.contextmanager
def _quiet_imageio() -> Iterator[None]:
    """imageio-ffmpeg logs "No frames have been written" when a failed render stops it;
    the error that stopped it is what the user should read, on one line."""
    log = logging.getLogger("imageio_ffmpeg")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


@contextlib.contextmanager
def _ffmpeg(tmp: Path, size: tuple[int, int], fps: float, *, codec: str,
            params: list[str], pix_fmt_out: str) -> Iterator[FrameSink]:
    import imageio_ffmpeg

    kw: dict[str, Any] = {"codec": codec, "output_params": params, "macro_block_size": 1,
                          "ffmpeg_log_level": "error", "quality": None,
                          "pix_fmt_out": pix_fmt_out}
    gen = imageio_ffmpeg.write_frames(str(tmp), size, fps=fps, **kw)
    try:
        # ffmpeg starts on the generator's first send, in the writer thread (see
        # _Threaded): it inherits that thread's scheduling policy.
        worker = _Threaded(lambda f: gen.send(f), start=lambda: gen.send(None))
    except BaseException:
        # Stops ffmpeg if it had started; never replaces the error that got us here.
        with _quiet_imageio(), contextlib.suppress(Exception):
            gen.close()
        raise
    ok = False
    try:
        yield FrameSink(lambda f: worker.put(_check_frame(f, size)), size, fps)
        worker.join()
        ok = True
    finally:
        if not ok:
            with contextlib.suppress(BaseException):
                worker.join()
            with _quiet_imageio():
                gen.close()  # stops ffmpeg before the temp file is removed
        else:
            gen.close()  # waits for ffmpeg to finish the file


def _gif_facts(path: Path) -> tuple[int, tuple[int, int], float]:
    """Frames, size and mean frame rate of the GIF ffmpeg wrote."""
    from PIL import Image

    with Image.open(path) as im:
        n = int(getattr(im, "n_frames", 1))
        size = (int(im.size[0]), int(im.size[1]))
        total_ms = 0.0
        for i in range(n):
            im.seek(i)
            total_ms += float(im.info.get("duration", 0) or 0)
    fps = round(n * 1000.0 / total_ms, 2) if total_ms > 0 else 0.0
    return n, size, fps


@contextlib.contextmanager
def open_sink(path: str | os.PathLike[str], size: tuple[int, int], fps: float, *,
              quality: str = "normal", gif_width: int = 480,
              files: FileSet | None = None) -> Iterator[FrameSink]:
    """A frame sink writing ``path`` atomically; the format comes from the name.

    Parameters
    ----------
    path : path-like
        ``*.mp4`` (H.264, yuv420p, ``+faststart``), ``*.gif`` (ffmpeg palette, scaled to
        ``gif_width``, at most 25 fps), or a folder (see :func:`output_format`). A folder
        receives ``frame_00000.png``, ...: those names are replaced, ``frame_*.png`` left
        from a longer earlier render are removed (so the folder holds one sequence), and
        nothing else in the folder is touched.
    size : (int, int)
        Width, height of the frames.
    fps : float
    quality : {"draft", "normal", "high"}
        x264 CRF 28 / 20 / 16.
    files : leafwind._io.FileSet, optional
        Put a video file in place with this set's other files (a poster) when the set
        closes, instead of when the sink does. A frames folder is filled when the sink
        closes either way.

    Raises
    ------
    ExportError
        For a bad path or format, and ``cannot write 'PATH': reason`` for a file-system
        failure while setting up or finishing the output.
    """
    if quality not in QUALITY_CRF:
        raise ExportError(param="quality", value=quality,
                          allowed="one of " + ", ".join(map(repr, QUALITY_CRF)))
    fmt = check_output(path)
    w, h = size
    if fmt == "mp4" and (w % 2 or h % 2):
        raise ExportError(f"mp4 (yuv420p) needs an even width and height, got {w}x{h}")
    in_body = False
    try:
        if fmt == "frames":
            with _frames_folder(Path(path)) as (folder, finish):
                sink = FrameSink(_png_writer(path, folder, size), size, fps)
                in_body = True
                yield sink
                in_body = False
                finish(sink.count)
                sink.frames = sink.count
            return
        with _video_temp(path, files) as tmp:
            if fmt == "mp4":
                params = ["-crf", str(QUALITY_CRF[quality]), "-preset", "medium",
                          "-movflags", "+faststart", "-tune", "film"]
                with _ffmpeg(tmp, size, fps, codec="libx264", params=params,
                             pix_fmt_out="yuv420p") as sink:
                    in_body = True
                    yield sink
                    in_body = False
                sink.frames = sink.count
            else:
                gw = min(int(gif_width), w)
                gfps = min(float(fps), 25.0)
                vf = (f"fps={gfps:g},scale={gw}:-1:flags=lanczos,split[a][b];"
                      f"[a]palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=sierra2_4a")
                with _ffmpeg(tmp, size, fps, codec="gif", params=["-vf", vf, "-loop", "0"],
                             pix_fmt_out="pal8") as sink:
                    in_body = True
                    yield sink
                    in_body = False
                sink.frames, sink.size, sink.fps = _gif_facts(tmp)
    except OSError as exc:
        if in_body:
            raise
        raise _cannot(path, _os_reason(exc)) from None


@contextlib.contextmanager
def _video_temp(path: str | os.PathLike[str], files: FileSet | None) -> Iterator[Path]:
    """The video's temporary file: its own (renamed when the sink closes) or one of
    ``files`` (renamed with the set); removed either way if the render fails."""
    if files is None:
        with atomic_path(path) as tmp:
            yield tmp
        return
    tmp = files.add(path)
    try:
        yield tmp
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _png_writer(path: str | os.PathLike[str], folder: Path, size: tuple[int, int]) -> Any:
    n = [0]

    def write_png(frame: np.ndarray) -> None:
        from PIL import Image

        try:
            Image.fromarray(_check_frame(frame, size)).save(
                folder / f"frame_{n[0]:05d}.png", compress_level=3)
        except OSError as exc:
            raise _cannot(path, _os_reason(exc)) from None
        n[0] += 1

    return write_png


@contextlib.contextmanager
def _frames_folder(target: Path) -> Iterator[tuple[Path, Any]]:
    """A temporary folder for the frames, and ``finish(n)`` that moves them into ``target``.

    The user's folder is never replaced or emptied: ``finish`` creates it if missing (with
    the umask's mode), moves ``frame_00000.png`` ... in (replacing those names only) and
    removes the ``frame_*.png`` of an earlier, longer render. The temporary folder lies
    inside ``target`` when it exists (the only folder the render needs to write), else
    beside it, so an interrupted render leaves no new folder; it is removed either way
    (and one a killed render left is removed by the next, :func:`leafwind._io.temp_folder`).
    """
    target = Path(os.path.abspath(target))
    where = target if target.is_dir() else target.parent
    where.mkdir(parents=True, exist_ok=True)
    tmp = temp_folder(target, where)

    def finish(n: int) -> None:
        target.mkdir(exist_ok=True)
        for i in range(n):
            name = f"frame_{i:05d}.png"
            os.replace(tmp / name, target / name)
        for old in target.iterdir():
            m = _FRAME_NAME.fullmatch(old.name)
            if (m and int(m.group(1)) >= n and old.name == f"frame_{int(m.group(1)):05d}.png"
                    and not old.is_dir()):
                old.unlink()

    try:
        yield tmp, finish
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


#: The frames folder of a render made in pieces (``leafwind render --segments``): the
#: same temporary folder and the same ``finish(n)`` as a one-piece render's.
frames_folder = _frames_folder
