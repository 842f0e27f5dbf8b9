"""The one progress bar of leafwind's long jobs (render, export, poses).

A ``progress(done, total)`` callback that draws a rich bar on stderr, only where stderr is
a terminal: a log or a pipe gets no bar and no stray blank line. The library's long
functions take such a callback (``progress=``) and never print themselves.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["ProgressFn", "bar_columns", "progress_bar", "terminal_console"]

ProgressFn = Callable[[int, int], None]


def terminal_console(console: Any = None) -> Any:
    """``console``, or a rich console on stderr, where it is a terminal; None elsewhere."""
    from rich.console import Console

    if console is None:
        console = Console(stderr=True, highlight=False) if sys.stderr.isatty() else None
    return console if console is not None and console.is_terminal else None


def bar_columns(label: str, *fields: str) -> list[Any]:
    """The bar's columns: ``label``, the bar, done/total, ``fields`` (rich text templates),
    elapsed time and ETA."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return [TextColumn(label), BarColumn(), MofNCompleteColumn(),
            *(TextColumn(f) for f in fields),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]


@contextmanager
def progress_bar(label: str, *, rate: str | None = None,
                 console: Any = None) -> Iterator[ProgressFn | None]:
    """Yield a ``progress(done, total)`` callback, or None where no bar is drawn.

    Parameters
    ----------
    label : str
        Text before the bar ("rendering", "baking leaves").
    rate : str, optional
        Unit of a live rate column (``"fps"``: items done per second).
    console : rich.console.Console, optional
        Where to draw; default stderr, and only when stderr is a terminal.
    """
    from rich.progress import Progress

    console = terminal_console(console)
    if console is None:
        yield None
        return
    columns = bar_columns(label, *(["{task.fields[rate]} " + rate] if rate else []))
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(label, total=None, rate="-")
        start = time.perf_counter()

        def progress(done: int, total: int) -> None:
            per_s = done / max(time.perf_counter() - start, 1e-9)
            bar.update(task, completed=done, total=total, rate=f"{per_s:.1f}")

        yield progress
