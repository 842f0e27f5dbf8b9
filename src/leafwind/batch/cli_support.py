"""What ``leafwind batch`` does, as a function the CLI calls (and tests can call)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["EXIT_FAILED", "batch_progress", "run_batch"]

#: ``leafwind batch``'s exit status when the batch ran and some of its jobs failed.
EXIT_FAILED = 3


@contextmanager
def batch_progress(console: Any = None) -> Iterator[Callable[[Any], None] | None]:
    """A progress callback over jobs (done, running, failed, ETA) drawing a rich bar on
    stderr where stderr is a terminal; None elsewhere."""
    from rich.progress import Progress

    from leafwind._progress import bar_columns, terminal_console

    console = terminal_console(console)
    if console is None:
        yield None
        return
    columns = bar_columns("jobs", "{task.fields[running]} running, {task.fields[failed]} failed")
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("jobs", total=None, running=0, failed=0)

        def progress(p: Any) -> None:
            # Skipped jobs count as done for the bar but not for its rate (ETA).
            bar.update(task, completed=p.done + p.skipped + p.failed, total=p.total,
                       running=p.running, failed=p.failed)

        yield progress


def run_batch(plan: Path, *, output: Path | None, executor: str, address: str | None,
              workers: int | None, force: bool, echo: Callable[..., None] | None = None
              ) -> int:
    """Load and check the plan (every job, before any runs), run it, print the summary;
    return the exit status: 0, or :data:`EXIT_FAILED` when some job failed."""
    import typer

    from leafwind.batch import load_plan, make_executor, run_plan

    say = echo or typer.echo
    outdir = output if output is not None else plan.with_suffix("")
    if output is None and outdir == plan:
        outdir = plan.with_name(plan.name + ".out")
    p = load_plan(plan)
    res = p.resources
    ex = make_executor(executor, address=address, workers=workers, num_cpus=res.num_cpus,
                       num_gpus=res.num_gpus, max_retries=res.retries)
    t0 = time.perf_counter()
    ex.start()  # a cluster that is not there fails now, before anything is written
    with batch_progress() as progress:
        result = run_plan(p, outdir, executor=ex, force=force, progress=progress)
    result.seconds = time.perf_counter() - t0
    for job_id, error in result.failed.items():
        say(f"leafwind: job {job_id} failed ({res.retries + 1} attempts): {error}", err=True)
    say(result.summary())
    return 0 if result.ok else EXIT_FAILED
