"""The ``leafwind render`` job: a scene → frames → a video file, streamed and atomic."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from leafwind.errors import RenderError

__all__ = ["QUALITY", "RenderResult", "parse_size", "render_video"]

#: quality → (MSAA samples, shadow map size, lamina detail)
QUALITY = {"draft": (0, 1024, 3), "normal": (4, 2048, 6), "high": (8, 4096, 10)}


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` → ``(1280, 720)``."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise RenderError(f"--size must look like 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise RenderError(f"--size must be within 16..8192 each, got {text!r}")
    return w, h


@dataclass(frozen=True)
class RenderResult:
    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    seconds: float
    render_seconds: float
    poster: Path | None
    #: Where the motion was evaluated ("gpu" or "cpu"), and why GPU motion fell back.
    motion: str = "gpu"
    motion_fallback: str | None = None


def render_video(scene: Any, output: str | os.PathLike[str], *, duration: float | None = None,
                 fps: float | None = None, size: tuple[int, int] | None = None,
                 quality: str = "normal", motion: str = "gpu", poster: str | None = None,
                 poster_time: float | None = None,
                 progress: Callable[[int, int], None] | None = None) -> RenderResult:
    """Render ``scene`` to ``output`` (.mp4, .gif or a folder of PNGs).

    Everything is validated before the first frame; the output is written under a
    temporary name and renamed at the end, so an error or Ctrl-C leaves no partial file.
    ``progress(done, total)`` is called after every frame.
    """
    from leafwind.export.video import open_sink, output_format

    output_format(output)
    if quality not in QUALITY:
        raise RenderError(f"quality must be one of {tuple(QUALITY)}, got {quality!r}")
    cfg = scene.config
    duration = float(cfg.duration if duration is None else duration)
    fps = float(cfg.fps if fps is None else fps)
    if not (0 < duration <= 3600):
        raise RenderError(f"duration must be in (0, 3600] s, got {duration}")
    if not (0 < fps <= 240):
        raise RenderError(f"fps must be in (0, 240], got {fps}")
    size = size or (int(cfg.output.width), int(cfg.output.height))
    n = max(1, round(duration * fps))
    if poster is not None:
        from leafwind.plot import check_png_path

        check_png_path(poster, "--poster")
    from leafwind.render.renderer import Renderer

    samples, shadow, detail = QUALITY[quality]
    r = Renderer(scene, size=size, samples=samples, shadow_size=shadow, detail=detail,
                 motion=motion)
    t0 = time.perf_counter()
    t_render = 0.0
    keep = None
    pt = duration * 0.5 if poster_time is None else poster_time
    poster_frame = min(n - 1, max(0, round(pt * fps)))
    try:
        with open_sink(output, size, fps, quality=quality) as sink:
            for i in range(n):
                a = time.perf_counter()
                frame = r.render(i / fps)
                t_render += time.perf_counter() - a
                if i == poster_frame and poster is not None:
                    keep = frame.copy()
                sink.write(frame)
                if progress is not None:
                    progress(i + 1, n)
    finally:
        r.release()
    poster_path = None
    if poster is not None and keep is not None:
        import io

        from PIL import Image

        from leafwind._io import write_bytes_atomic

        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(keep)).save(buf, format="PNG", optimize=True)
        poster_path = write_bytes_atomic(poster, buf.getvalue())
    return RenderResult(Path(output), n, size, fps, time.perf_counter() - t0, t_render,
                        poster_path, r.motion_used, r.motion_fallback)
