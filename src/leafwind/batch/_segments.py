"""One render split into frame ranges, rendered in parallel, joined without re-encoding.

Frame ``i`` is drawn at ``t = i / fps`` by a renderer of the same scene (the whole
clip's duration, so the same noise), whichever range it falls in: the renderer keeps no
state from frame to frame (the viewer's cross-fade of a changed scene is the only one,
and a render never changes its scene), so a frames folder is the same bytes for any
split. An mp4 is encoded one range at a time: each range is its own stream, starting on
a key frame and referring to no frame outside it (a closed GOP), and ffmpeg's concat
demuxer joins them, copying the packets: frame count and timestamps are those of the
whole clip; the pixels differ from a one-piece encode only by encoder noise (each range
starts on a key frame where the one-piece encode has a predicted one).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from leafwind._budget import MAX_LEAF_FRAMES, MemoryBudget
from leafwind.errors import ExportError, RenderError

__all__ = ["SegmentResult", "render_range", "render_segments", "split_frames"]


@dataclass(frozen=True)
class SegmentResult:
    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    seconds: float
    segments: int
    executor: str
    poster: Path | None = None


def split_frames(n: int, k: int) -> list[tuple[int, int]]:
    """``k`` contiguous ranges ``[start, stop)`` covering ``range(n)``, sizes within one."""
    q, r = divmod(n, k)
    out, a = [], 0
    for i in range(k):
        b = a + q + (1 if i < r else 0)
        out.append((a, b))
        a = b
    return out


def render_range(spec: dict[str, Any], stage: str, index: int, start: int, stop: int,
                 poster_frame: int | None) -> dict[str, Any]:
    """Render frames ``[start, stop)`` of ``spec``'s scene into ``stage``: an mp4
    segment ``seg_NNNN.mp4`` or a folder ``seg_NNNN/`` of ``frame_00000.png``, ...
    (the writer of ``leafwind render``), and ``poster.png`` if the poster frame is in
    the range. Runs in a worker; returns ``{"index", "frames", "seconds", "worker"}``."""
    from leafwind.batch._job import worker_name
    from leafwind.export.video import open_sink
    from leafwind.render.job import QUALITY, _write_png
    from leafwind.render.renderer import Renderer
    from leafwind.scene import Scene
    from leafwind.scene.config import SceneConfig

    t0 = time.perf_counter()
    scene = Scene(SceneConfig.model_validate(spec["scene"]), base_dir=Path(spec["base_dir"]))
    cfg = scene.config
    fps, size = float(cfg.fps), (int(cfg.output.width), int(cfg.output.height))
    samples, shadow, detail = QUALITY[spec["quality"]]
    root = Path(stage)
    # A str: Path() would drop the "/" that asks for a folder of frames.
    name = str(root / f"seg_{index:04d}") + (".mp4" if spec["format"] == "mp4" else "/")
    r = Renderer(scene, size=size, samples=samples, shadow_size=shadow, detail=detail,
                 motion=spec["motion"])
    try:
        with open_sink(name, size, fps, quality=spec["quality"]) as sink:
            for i in range(start, stop):
                frame = r.render(i / fps)
                if i == poster_frame:
                    p = root / "poster.png"
                    _write_png(p, p, frame)
                sink.write(frame)
    finally:
        r.release()
    return {"index": index, "frames": stop - start, "seconds": time.perf_counter() - t0,
            "worker": worker_name()}


def _concat(parts: list[Path], target: Path, tmp: Path) -> None:
    """Join mp4 segments into ``tmp`` without re-encoding (ffmpeg's concat demuxer)."""
    import imageio_ffmpeg

    listing = tmp.with_name(tmp.name + ".txt")
    # The demuxer's own quoting: a path inside single quotes, each ' written '\''.
    listing.write_text("".join("file '" + str(p).replace("'", "'\\''") + "'\n"
                               for p in parts), "utf-8")
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-y",
           "-f", "concat", "-safe", "0", "-i", str(listing), "-c", "copy",
           "-movflags", "+faststart", "-f", "mp4", str(tmp)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    finally:
        with contextlib.suppress(OSError):
            listing.unlink()
    if done.returncode != 0:
        text = " ".join(done.stderr.split())[-300:] or f"exit status {done.returncode}"
        raise ExportError(f"cannot write {str(target)!r}: joining the segments failed: "
                          f"{text}")


def render_segments(scene: Any, output: str | os.PathLike[str], *, segments: int,
                    executor: Any = "local", workers: int | None = None,
                    address: str | None = None, duration: float | None = None,
                    fps: float | None = None, size: tuple[int, int] | None = None,
                    quality: str = "normal", motion: str = "gpu",
                    poster: str | os.PathLike[str] | None = None,
                    max_memory: int | str | MemoryBudget | None = None,
                    max_leaf_frames: int | None = MAX_LEAF_FRAMES,
                    progress: Callable[[int, int], None] | None = None) -> SegmentResult:
    """Render ``scene`` to ``output`` as ``segments`` frame ranges in parallel.

    Parameters
    ----------
    scene : Scene
    output : path-like
        An ``.mp4`` (ranges encoded as closed-GOP segments, joined without re-encoding)
        or a folder of PNG frames (the same bytes as a one-piece render). A GIF is
        refused: its palette is made from all its frames.
    segments : int
        Frame ranges, 1 to the number of frames.
    executor : {"local", "ray"} or an executor object
        Where the ranges render (see :func:`leafwind.batch.run_plan`); ``workers`` and
        ``address`` as there.
    duration, fps, size, quality, motion, poster, max_memory, max_leaf_frames
        As :func:`leafwind.render.job.render_video`; the budgets are those of one worker
        (each renders the whole scene, a part of the frames).
    progress : callable, optional
        ``progress(done, total)`` in segments.

    Returns
    -------
    SegmentResult

    Notes
    -----
    The ranges are written beside ``output`` (shared storage, for a cluster) in a
    temporary folder and put in place at the end; Ctrl-C or a failed range leaves no
    partial output and the older one untouched.
    """
    from leafwind._budget import check_estimate, memory_budget
    from leafwind._io import FileSet, temp_folder
    from leafwind.batch._executors import make_executor
    from leafwind.export.video import check_output, check_output_file, frames_folder
    from leafwind.render.job import QUALITY, check_render_settings
    from leafwind.scene.budget import render_estimate

    fmt = check_output(output)
    if fmt == "gif":
        raise RenderError(param="segments", value=segments,
                          allowed="1 for a GIF (its palette is made from all its frames); "
                                  "split an mp4 or a frames folder")
    duration, fps, size = check_render_settings(scene, fmt, duration=duration, fps=fps,
                                                size=size, quality=quality)
    n = max(1, round(duration * fps))
    if isinstance(segments, bool) or not isinstance(segments, int) or not 1 <= segments <= n:
        raise RenderError(param="segments", value=segments,
                          allowed=f"an integer in [1, {n}] (the frames)")
    if poster is not None:
        from leafwind.plot import check_png_path

        check_png_path(poster, "poster")
        check_output_file(poster)
    samples, shadow, _ = QUALITY[quality]
    check_estimate(render_estimate(scene, duration=duration, fps=fps, size=size,
                                   samples=samples, shadow_size=shadow, fmt=fmt),
                   memory_budget(max_memory), max_leaf_frames=max_leaf_frames)
    scene.check()
    data = scene.config.model_dump(mode="json", exclude_unset=True)
    data.update(duration=duration, fps=fps)
    data.setdefault("output", {}).update(width=size[0], height=size[1])
    spec = {"scene": data, "base_dir": str(Path(scene.base_dir).resolve()),
            "quality": quality, "motion": motion, "format": fmt}
    poster_frame = None if poster is None else min(n - 1, max(0, round(duration * 0.5 * fps)))
    ex = executor if not isinstance(executor, str) else make_executor(
        executor, address=address, workers=workers)
    target = Path(os.path.abspath(output))
    where = target.parent
    where.mkdir(parents=True, exist_ok=True)
    stage = temp_folder(target, where)
    t0 = time.perf_counter()
    inflight: list[Any] = []
    try:
        ex.start()
        ranges = split_frames(n, segments)
        queue = list(enumerate(ranges))
        done = 0
        while queue or inflight:
            while queue and len(inflight) < ex.workers:
                i, (a, b) = queue.pop(0)
                pf = poster_frame if poster_frame is not None and a <= poster_frame < b \
                    else None
                inflight.append(ex.submit(i, render_range, spec, str(stage), i, a, b, pf,
                                          gpu=True))
            for task, _value, crash in ex.wait(inflight, 0.2):
                inflight.remove(task)
                if crash is not None:
                    raise RenderError(f"segment {task.key + 1} of {segments} failed: {crash}")
                done += 1
                if progress is not None:
                    progress(done, segments)
        with FileSet() as files:
            poster_tmp = None if poster is None else files.add(poster)
            if poster_tmp is not None:
                os.replace(stage / "poster.png", poster_tmp)
            if fmt == "mp4":
                tmp = files.add(target)
                _concat([stage / f"seg_{i:04d}.mp4" for i in range(segments)], target, tmp)
            else:
                with frames_folder(target) as (folder, finish):
                    for i, (a, b) in enumerate(ranges):
                        seg = stage / f"seg_{i:04d}"
                        for j in range(b - a):
                            os.replace(seg / f"frame_{j:05d}.png",
                                       folder / f"frame_{a + j:05d}.png")
                    finish(n)
    except BaseException as exc:
        cancel = getattr(ex, "cancel", None)
        with contextlib.suppress(BaseException):
            if cancel is not None:
                cancel(inflight)
            ex.stop()
        if isinstance(exc, Exception) and not isinstance(exc, RenderError | ExportError):
            raise RenderError(f"segmented render failed: {type(exc).__name__}: {exc}") from exc
        raise
    else:
        ex.close()
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return SegmentResult(target, n, size, fps, time.perf_counter() - t0, segments,
                         getattr(ex, "name", ""), None if poster is None else Path(poster))
