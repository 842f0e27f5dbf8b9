"""What ``leafwind render`` does, as a function the CLI calls (and tests can call).

Everything that can fail on the user's input fails in :func:`run_render` before the
progress bar starts, so an error is one line on stderr and nothing else.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from leafwind._progress import progress_bar

if TYPE_CHECKING:
    from leafwind.render.job import RenderJob, RenderResult

__all__ = ["check_scene_render", "run_render", "scene_output"]


def scene_output(scene: object, scene_file: Path | None, *,
                 allow_outside: bool = False) -> str:
    """The scene's ``[output] path``, relative to the scene file's folder (like its other
    file names); the embedded default scene's is relative to the current folder.

    A scene file is data that may come from anyone, so its path must stay inside the
    scene file's folder once ``..`` and symlinks are resolved: an absolute path, or one
    that climbs out, raises :class:`~leafwind.errors.ConfigError` (key ``output.path``)
    unless ``allow_outside``. (``-o`` names the output without this check.)
    """
    from leafwind.errors import ConfigError

    text = str(scene.config.output.path)  # type: ignore[attr-defined]
    if "\0" in text:
        raise ConfigError(param="output.path", value=text, allowed="a path without NUL bytes")
    p = Path(text)
    if scene_file is None:
        out = p
    else:
        out = Path(scene_file).parent / p
        if not allow_outside:
            _check_inside(out, Path(scene_file).parent, text)
    # A str, as Path() would drop the trailing slash that says "a folder of frames".
    return str(out) + "/" if text.endswith(("/", os.sep)) else str(out)


def _check_inside(out: Path, folder: Path, text: str) -> None:
    from leafwind.errors import ConfigError

    root = os.path.normcase(os.path.realpath(folder))
    where = os.path.realpath(out)
    if os.path.commonpath([root, os.path.normcase(where)]) == root:
        return
    through = ("" if where == os.path.abspath(out)
               else f" once symlinks are resolved (it is {where!r})")
    raise ConfigError(
        param="output.path", value=text,
        allowed=f"inside the scene file's folder {str(folder)!r}{through}; name the output "
                f"with -o, or pass --allow-outside-output to write outside it")


def check_scene_render(scene: object, scene_file: Path | None, *, probe: bool = False,
                       allow_outside: bool = False) -> str:
    """Check what ``leafwind render SCENE`` (no ``-o``) takes from the scene: its ``[output]
    path`` (inside the scene's folder unless ``allow_outside``, see :func:`scene_output`;
    a video or a folder of frames) and its ``[output]`` size for that format, with errors
    naming those keys (``FILE: output.path must be ...``). ``probe`` also checks that the
    path can be written (a probe file, removed at once). Returns the path."""
    from leafwind.export.video import check_output, output_format
    from leafwind.render.job import check_render_settings

    with scene.keys("output.path", {"output": "output.path"}):  # type: ignore[attr-defined]
        out = scene_output(scene, scene_file, allow_outside=allow_outside)
        fmt = check_output(out) if probe else output_format(out)
    check_render_settings(scene, fmt)
    return out


def run_render(*, scene: Path | None, output: Path | str | None, duration: float | None,
               fps: float | None, size: str | None, seed: int | None, quality: str,
               motion: str, poster: Path | None,
               allow_outside_output: bool = False, max_memory: str | None = None,
               max_leaf_frames: str | int | None = None, segments: int | None = None,
               executor: str = "local", address: str | None = None,
               workers: int | None = None) -> list[str]:
    """Render and return the lines to print; raises LeafwindError on bad input (past the
    memory or work budget too, naming ``--max-memory`` / ``--max-leaf-frames``).

    ``segments`` splits the frames into ranges rendered in parallel on ``executor``
    (:func:`leafwind.batch.render_segments`)."""
    from leafwind._budget import MAX_LEAF_FRAMES, memory_budget, parse_count
    from leafwind._text import plural
    from leafwind.export.video import check_output
    from leafwind.render.job import parse_size, prepare_render
    from leafwind.scene import load_scene

    if output is not None:
        check_output(output)
    dims = parse_size(size) if size is not None else None
    budget = memory_budget(max_memory, name="--max-memory")
    work = (MAX_LEAF_FRAMES if max_leaf_frames is None
            else parse_count(max_leaf_frames, "--max-leaf-frames"))
    sc = load_scene(scene)
    if seed is not None:
        sc = sc.with_(seed=seed)
    out = output if output is not None else check_scene_render(
        sc, scene, probe=True, allow_outside=allow_outside_output)
    if segments is None and (executor != "local" or address is not None
                             or workers is not None):
        from leafwind.errors import RenderError

        raise RenderError("give it with --executor, --address or --workers (they say where "
                          "the frame ranges render)", param="segments")
    if segments is not None:
        return _run_segments(sc, out, segments=segments, executor=executor, address=address,
                             workers=workers, duration=duration, fps=fps, size=dims,
                             quality=quality, motion=motion, poster=poster,
                             max_memory=budget, max_leaf_frames=work)
    job = prepare_render(sc, out, duration=duration, fps=fps, size=dims, quality=quality,
                         motion=motion, poster=poster, max_memory=budget,
                         max_leaf_frames=work)
    with job:
        res = _run_with_progress(job)
    lines = []
    if res.motion_fallback is not None:
        lines.append(f"note: GPU motion cannot pose this rig ({res.motion_fallback}); "
                     f"used CPU motion")
    n = res.frames
    lines.append(f"wrote {out} ({plural(n, 'frame')}, "
                 f"{res.size[0]}x{res.size[1]}, {res.fps:g} fps) in {res.seconds:.1f} s "
                 f"({job.frames / res.seconds:.1f} fps)")
    if res.poster is not None:
        lines.append(f"wrote {res.poster}")
    return lines


def _run_segments(scene: object, out: Path | str, **options: object) -> list[str]:
    from leafwind._text import plural
    from leafwind.batch import render_segments

    with progress_bar("segments") as progress:
        res = render_segments(scene, out, progress=progress, **options)  # type: ignore[arg-type]
    lines = [f"wrote {out} ({plural(res.frames, 'frame')}, {res.size[0]}x{res.size[1]}, "
             f"{res.fps:g} fps; {plural(res.segments, 'segment')} on {res.executor}) in "
             f"{res.seconds:.1f} s"]
    if res.poster is not None:
        lines.append(f"wrote {res.poster}")
    return lines


def _run_with_progress(job: RenderJob) -> RenderResult:
    """The job, with the frames' progress bar where stderr is a terminal."""
    with progress_bar("rendering", rate="fps") as progress:
        return job.run(progress) if progress is not None else job.run()
