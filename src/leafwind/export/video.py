"""Frames to files: MP4 (libx264), GIF or a folder of PNGs, streamed and atomic.

Frames arrive one at a time (``(H, W, 3)`` uint8) and go straight to the encoder, so
memory stays flat however long the video. Every output is written under a temporary name
beside the target and renamed at the end (:func:`leafwind._io.atomic_path`); an
interrupted or failed render leaves no partial file and the previous file untouched.
No OpenGL here: this module takes arrays.
"""

from __future__ import annotations

import contextlib
import os
import queue
import shutil
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from leafwind._io import atomic_path
from leafwind.errors import ExportError

__all__ = ["FORMATS", "QUALITY_CRF", "FrameSink", "open_sink", "output_format"]

FORMATS = ("mp4", "gif", "frames")
QUALITY_CRF = {"draft": 28, "normal": 20, "high": 16}


def output_format(path: str | os.PathLike[str]) -> str:
    """``"mp4"``, ``"gif"`` or ``"frames"`` (a folder: no suffix, or a trailing slash)."""
    text = os.fspath(path)
    p = Path(text)
    if text.endswith(("/", os.sep)) or p.is_dir() or p.suffix == "":
        return "frames"
    suf = p.suffix.lower()
    if suf in (".mp4", ".m4v", ".mov"):
        return "mp4"
    if suf == ".gif":
        return "gif"
    raise ExportError(f"output must end in .mp4, .gif or be a folder for PNG frames, got {text}")


class FrameSink:
    """Receives frames; closed by :func:`open_sink`'s context manager."""

    def __init__(self, write: Any, close: Any) -> None:
        self._write = write
        self._close = close
        self.count = 0

    def write(self, frame: np.ndarray) -> None:
        self._write(frame)
        self.count += 1


class _Threaded:
    """Feed a blocking writer from a thread, so rendering and encoding overlap."""

    def __init__(self, write: Any, depth: int = 3) -> None:
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._write = write
        self._error: BaseException | None = None
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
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
def _ffmpeg(tmp: Path, size: tuple[int, int], fps: float, *, codec: str,
            params: list[str], pix_fmt_out: str) -> Iterator[FrameSink]:
    import imageio_ffmpeg

    kw: dict[str, Any] = {"codec": codec, "output_params": params, "macro_block_size": 1,
                          "ffmpeg_log_level": "error", "quality": None,
                          "pix_fmt_out": pix_fmt_out}
    gen = imageio_ffmpeg.write_frames(str(tmp), size, fps=fps, **kw)
    gen.send(None)
    worker = _Threaded(lambda f: gen.send(f))
    ok = False
    try:
        yield FrameSink(lambda f: worker.put(_check_frame(f, size)), None)
        worker.join()
        ok = True
    finally:
        if not ok:
            with contextlib.suppress(BaseException):
                worker.join()
        gen.close()  # waits for ffmpeg (or stops it) before the temp file is removed


@contextlib.contextmanager
def open_sink(path: str | os.PathLike[str], size: tuple[int, int], fps: float, *,
              quality: str = "normal", gif_width: int = 480) -> Iterator[FrameSink]:
    """A frame sink writing ``path`` atomically; the format comes from the name.

    Parameters
    ----------
    path : path-like
        ``*.mp4`` (H.264, yuv420p, ``+faststart``), ``*.gif`` (ffmpeg palette, scaled to
        ``gif_width``, at most 25 fps), or a folder (``frame_00000.png``, ...).
    size : (int, int)
        Width, height of the frames.
    fps : float
    quality : {"draft", "normal", "high"}
        x264 CRF 28 / 20 / 16.
    """
    fmt = output_format(path)
    if quality not in QUALITY_CRF:
        raise ExportError(f"quality must be one of {tuple(QUALITY_CRF)}, got {quality!r}")
    w, h = size
    if fmt == "mp4" and (w % 2 or h % 2):
        raise ExportError(f"mp4 (yuv420p) needs an even width and height, got {w}x{h}")
    if fmt == "frames":
        with _atomic_folder(Path(path)) as folder:
            def write_png(frame: np.ndarray, _n=[0]) -> None:  # noqa: B006
                from PIL import Image

                Image.fromarray(_check_frame(frame, size)).save(
                    folder / f"frame_{_n[0]:05d}.png", compress_level=3)
                _n[0] += 1

            yield FrameSink(write_png, None)
        return
    with atomic_path(path) as tmp:
        if fmt == "mp4":
            params = ["-crf", str(QUALITY_CRF[quality]), "-preset", "medium",
                      "-movflags", "+faststart", "-tune", "film"]
            with _ffmpeg(tmp, size, fps, codec="libx264", params=params,
                         pix_fmt_out="yuv420p") as sink:
                yield sink
        else:
            gw = min(int(gif_width), w)
            gfps = min(float(fps), 25.0)
            vf = (f"fps={gfps:g},scale={gw}:-1:flags=lanczos,split[a][b];"
                  f"[a]palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=sierra2_4a")
            with _ffmpeg(tmp, size, fps, codec="gif", params=["-vf", vf, "-loop", "0"],
                         pix_fmt_out="pal8") as sink:
                yield sink


@contextlib.contextmanager
def _atomic_folder(target: Path) -> Iterator[Path]:
    """A temporary folder beside ``target``, renamed onto it on success."""
    parent = target.parent if str(target.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=parent))
    try:
        yield tmp
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=parent))
            old.rmdir()
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
