"""What ``leafwind poses`` and ``leafwind scene check`` do, as functions (the CLI only
parses arguments)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from leafwind._budget import (
    PLOT_BYTES,
    Estimate,
    Part,
    check_estimate,
    memory_budget,
)
from leafwind.scene.budget import poses_estimate
from leafwind.scene.poses_file import POSES_ARRAYS

__all__ = ["COMMAND_CHECKS", "check_scene", "check_scene_budgets", "check_time_options",
           "parse_points", "poses_budget_estimate", "run_poses", "run_wind"]


def _render_settings(scene: Any, scene_file: Path | None, *,
                     allow_outside: bool = False) -> None:
    from leafwind.render.cli_support import check_scene_render

    check_scene_render(scene, scene_file, allow_outside=allow_outside)


def _export_keys(scene: Any, scene_file: Path | None, **_: Any) -> None:
    from leafwind.errors import LeafwindError
    from leafwind.export.gltf import key_times

    try:
        key_times(scene.config.duration, scene.config.fps)
    except LeafwindError as exc:
        raise scene.error("fps", f"export: {exc}") from None


#: What ``leafwind scene check`` runs after the scene's own checks (:meth:`Scene.checks`):
#: the checks ``render``, ``export`` and ``poses`` make of the settings they take from the
#: scene, as ``(what, check(scene, scene_file, allow_outside=...))``. A check raises a
#: ConfigError naming the key, or returns None or a line to print (an estimate, a note).
#: Anything ``scene check`` passes, those commands accept (``allow_outside``: as
#: ``render --allow-outside-output`` does).
COMMAND_CHECKS: list[tuple[str, Callable[..., str | None]]] = [
    ("render: [output] path and size", _render_settings),  # type: ignore[list-item]
    ("export: key times", _export_keys),  # type: ignore[list-item]
]


def check_scene(scene: Any, scene_file: Path | None, *,
                allow_outside_output: bool = False) -> list[str]:
    """Run every check of ``leafwind scene check`` on a loaded scene: its own
    (:meth:`Scene.check`), then :data:`COMMAND_CHECKS`; return the lines they report."""
    scene.check()
    lines = []
    for _, check in COMMAND_CHECKS:
        line = check(scene, scene_file, allow_outside=allow_outside_output)
        if line:
            lines.append(line)
    return lines

_PROGRESS_WORK = 2_000_000  # leaf-frames above which a progress bar is shown


def check_time_options(duration: float | None, fps: float | None) -> None:
    """Check ``--duration`` / ``--fps`` against the limits every command shares
    (:mod:`leafwind.scene.limits`); None: the scene's (already checked)."""
    from leafwind.scene.limits import check_duration, check_fps

    if duration is not None:
        check_duration(duration, "duration")
    if fps is not None:
        check_fps(fps, "fps")


def check_scene_budgets(scene: Any, *, render_quality: tuple[int, int],
                        max_memory: str | int | None = None,
                        max_leaf_frames: str | int | None = None) -> str:
    """Check what ``render``, ``export`` and ``poses`` of ``scene`` (at its own settings)
    will need against the budgets, before anything is built; return the line that
    ``scene check`` prints, or raise the first refusal (so a scene ``check`` passes is a
    scene those commands accept at these budgets).

    ``render_quality`` is (MSAA samples, shadow map size) of the render's default
    quality; the render's format comes from the scene's ``[output] path``.
    """
    from leafwind._budget import MAX_LEAF_FRAMES, format_bytes, format_count, parse_count
    from leafwind.scene.budget import export_estimate, render_estimate

    budget = memory_budget(max_memory, name="--max-memory")
    work = (MAX_LEAF_FRAMES if max_leaf_frames is None
            else parse_count(max_leaf_frames, "--max-leaf-frames"))
    samples, shadow = render_quality
    fmt = "gif" if str(scene.config.output.path).lower().endswith(".gif") else "mp4"
    render = render_estimate(scene, samples=samples, shadow_size=shadow, fmt=fmt)
    export = export_estimate(scene)
    poses = poses_budget_estimate(scene)
    for est in (render, export, poses):
        check_estimate(est, budget, max_leaf_frames=work if est is not poses else None)
    return (f"estimate: render {format_bytes(render.memory)} and "
            f"{format_count(render.leaf_frames or 0)} leaf-frames; export "
            f"{format_bytes(export.memory)} and {format_count(export.leaf_frames or 0)} "
            f"leaf-keys; poses {format_bytes(poses.memory)}; budgets: memory {budget}, work "
            f"{format_count(work)} leaf-frames")


def poses_budget_estimate(scene: Any, *, plot: bool = False,
                          dtype: str = "float64") -> Estimate:
    """What ``leafwind poses`` of ``scene`` will need (with ``--plot``: the figure too;
    ``dtype``: of the motion arrays)."""
    est = poses_estimate(scene, dtype=dtype)
    if not plot:
        return est
    return dataclasses.replace(est, parts=(*est.parts, Part("plot", PLOT_BYTES, ("plot",))))


def run_poses(scene: Any, *, output: Path, plot: Path | None = None,
              compare_helix: bool = False,
              max_memory: int | str | None = None,
              dtype: str = "float64") -> Path:
    """Compute the scene's poses, stream them into ``output`` (and ``plot``), return it.

    Every input and both output paths are checked before the work, the scene as
    ``render`` checks it (:meth:`Scene.check`: a broken outline fails here too); the two
    files are written as one set, both or neither. Before the scene is built, the memory
    the arrays will take is estimated from it (:func:`leafwind.scene.budget.poses_estimate`)
    and refused past the budget (``max_memory``, see
    :func:`leafwind._budget.memory_budget`): the arrays are streamed into the file a tile
    of leaves × frames at a time (:func:`~leafwind.scene.poses_file.stream_poses`), so
    the memory is the scene's and a tile's, whatever the file's size.
    ``dtype="float32"`` stores the motion arrays in float32 (half the file; docs/poses.md
    gives the precision).
    """
    from rich.console import Console

    from leafwind._io import check_outputs
    from leafwind._text import plural
    from leafwind.errors import ConfigError

    if Path(output).suffix.lower() != ".npz":
        raise ConfigError(param="output", value=str(output), allowed="a .npz file")
    from leafwind._validate import check_choice
    from leafwind.scene.poses_file import POSES_DTYPES

    check_choice("dtype", dtype, POSES_DTYPES, error=ConfigError)
    if plot is not None:
        from leafwind.plot import check_png_path

        check_png_path(plot, "plot")
    check_outputs(output, plot)  # before the work: a /proc target fails here
    check_estimate(poses_budget_estimate(scene, plot=plot is not None, dtype=dtype),
                   memory_budget(max_memory, name="--max-memory"))
    scene.check()
    from leafwind.scene.poses_file import stream_poses

    times = scene.times()
    head: dict[str, np.ndarray] = {}

    def write_npz(tmp: Path) -> None:  # streamed: a tile of leaves × frames in memory
        rows = 6 if plot is not None else 0
        if scene.n_leaves * times.size > _PROGRESS_WORK:
            from leafwind._progress import progress_bar

            with progress_bar("poses") as progress:
                head.update(stream_poses(scene, tmp, times, progress=progress, dtype=dtype,
                                         head=rows))
        else:
            head.update(stream_poses(scene, tmp, times, dtype=dtype, head=rows))

    def write_png(tmp: Path) -> None:
        from leafwind.scene.trajectories import trajectories_figure

        with open(tmp, "wb") as fh:
            fh.write(trajectories_figure(scene, head, compare_helix=compare_helix))
            fh.flush()
            os.fsync(fh.fileno())

    _write_outputs(output, write_npz, plot, write_png)
    out = Console(highlight=False)
    shapes = ", ".join(f"{k} {(scene.n_leaves, times.size, 4, 4)}" for k in POSES_ARRAYS[1:3])
    note = "" if dtype == "float64" else f", {dtype}"
    # soft_wrap: a narrow terminal wraps the line where it must, never inside a shape.
    out.print(f"wrote {output}: {plural(scene.n_leaves, 'leaf', 'leaves')} × "
              f"{plural(times.size, 'frame')} ({shapes}{note})", soft_wrap=True)
    if plot is not None:
        out.print(f"wrote {plot}", soft_wrap=True)
    return Path(output)


def _write_outputs(output: Path, npz: Any, plot: Path | None, png: Any) -> None:
    """The .npz and its plot as one set: both, or neither (the older files kept), the .npz
    first. ``npz``: its arrays (streamed into the file as it is compressed) or a function
    that writes it; ``png``: the plot's bytes or a function that writes it."""
    from leafwind._io import write_files_atomic
    from leafwind.export.arrays import npz_writer

    files: dict[Path, Any] = {Path(output): npz if callable(npz) else npz_writer(npz)}
    if plot is not None:
        files[Path(plot)] = png
    write_files_atomic(files)


#: Most ``--at`` points ``leafwind wind`` samples at once.
MAX_WIND_POINTS = 1000


def parse_points(texts: list[str]) -> np.ndarray:
    """``["X,Z", ...]`` (metres on the ground) as ``(P, 2)``; a bad one raises a
    :class:`~leafwind.errors.ConfigError` about ``at``."""
    from leafwind.errors import ConfigError

    if len(texts) > MAX_WIND_POINTS:
        raise ConfigError(param="at", value=f"{len(texts)} points",
                          allowed=f"at most {MAX_WIND_POINTS}")
    pts = []
    for text in texts:
        parts = str(text).split(",")
        try:
            xz = [float(v) for v in parts]
        except ValueError:
            xz = []
        if len(xz) != 2 or not all(np.isfinite(xz)) or max(abs(v) for v in xz) > 1e6:
            raise ConfigError(param="at", value=text,
                              allowed="X,Z: two finite numbers (metres), e.g. 1.5,-2")
        pts.append(xz)
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


def default_wind_points(scene: Any) -> np.ndarray:
    """Where ``leafwind wind`` samples without ``--at``: the leaves' centre on the ground,
    and one gust length across the wind from it, each side."""
    lay = scene.layout
    c = lay.leaf_rest[:, :3, 3].mean(axis=0)
    w = scene.wind
    d = w.unit_direction
    across = np.array([d[2], -d[0]])
    length = w.correlation_length if np.isfinite(w.correlation_length) else 5.0
    centre = np.array([c[0], c[2]])
    return np.stack([centre - length * across, centre, centre + length * across])


def run_wind(scene: Any, *, points: np.ndarray, output: Path,
             plot: Path | None = None,
             max_memory: int | str | None = None) -> dict[str, np.ndarray]:
    """Sample the scene's gust field (:meth:`Scene.wind_field`) at ``points`` (P, 2) over
    its frames; write ``output`` (.npz: ``times`` (T,), ``points`` (P, 2), ``gust``
    (P, T, 3)) and ``plot`` (a map at one time and the traces), both or neither."""
    from rich.console import Console

    from leafwind._io import check_outputs
    from leafwind.errors import ConfigError

    if Path(output).suffix.lower() != ".npz":
        raise ConfigError(param="output", value=str(output), allowed="a .npz file")
    if plot is not None:
        from leafwind.plot import check_png_path

        check_png_path(plot, "plot")
    check_outputs(output, plot)
    times = scene.times()
    est = Estimate("wind", (Part("gust samples", 2 * 24 * len(points) * times.size,
                                 ("duration", "fps", "at")),
                            *((Part("plot", PLOT_BYTES),) if plot is not None else ())),
                   leaves=len(points), frames=times.size)
    check_estimate(est, memory_budget(max_memory, name="--max-memory"))
    arrays = {"times": times, "points": np.asarray(points, dtype=np.float64),
              "gust": scene.wind_field(points, times)}
    png = None
    if plot is not None:
        from leafwind.plot import wind_figure

        png = wind_figure(scene, arrays)
    _write_outputs(output, arrays, plot, png)
    out = Console(highlight=False)
    out.print(f"wrote {output}: gust {arrays['gust'].shape} at {len(points)} points "
              f"(correlation length {scene.wind.correlation_length:.3g} m)", soft_wrap=True)
    if plot is not None:
        out.print(f"wrote {plot}", soft_wrap=True)
    return Path(output)
