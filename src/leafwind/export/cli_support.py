"""What ``leafwind export`` does, as a function the CLI calls (and tests can call).

Everything that can fail on the user's input fails before the progress bar starts; the
files are written atomically, so Ctrl-C leaves either whole files or none.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["export_progress", "run_export"]


def run_export(*, scene_file: Path | None, output: Path, duration: float | None,
               fps: float | None, seed: int | None, tolerance: float | None,
               loop: bool | None, texture_size: int) -> list[str]:
    """Export and return the lines to print; raises LeafwindError on bad input."""
    from leafwind.export.gltf import check_gltf_path, save_gltf
    from leafwind.scene import load_scene

    check_gltf_path(output, "--output")
    scene = load_scene(scene_file)
    if seed is not None:
        scene = scene.with_(seed=seed)
    with export_progress() as progress:
        paths = save_gltf(output, scene, duration=duration, fps=fps, tolerance=tolerance,
                          loop=loop, texture_resolution=texture_size, progress=progress)
    return [f"wrote {p}" for p in paths]


@contextmanager
def export_progress(console: Any = None) -> Iterator[Callable[[int, int], None] | None]:
    """A ``progress(done, total)`` callback drawing a bar over the leaves baked, or None
    (no bar) where the console is not a terminal: by default stderr, and only when it is a
    terminal, as ``render`` does (a log or a pipe gets no bar and no stray blank line)."""
    from rich.console import Console

    if console is None:
        console = Console(stderr=True, highlight=False)
        if not sys.stderr.isatty():
            console = None
    if console is None or not console.is_terminal:
        yield None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("baking leaves"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("export", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield progress
