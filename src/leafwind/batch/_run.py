"""Run a plan's jobs on an executor: resume, retries, the manifest, Ctrl-C."""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from leafwind.batch._executors import make_executor
from leafwind.batch._job import PARTIAL, file_entry, run_job
from leafwind.batch._manifest import MANIFEST, Manifest, read_manifest
from leafwind.batch._plan import Job, Plan
from leafwind.errors import ConfigError, ExportError

__all__ = ["BatchProgress", "BatchResult", "run_plan"]

#: How often (s) the runner looks at the executor when nothing has finished.
_POLL = 0.2
#: Up to this many jobs the manifest is rewritten after every job; past it, at most every
#: 2 s (and at the end, and on Ctrl-C), so that a huge plan does not spend its time
#: rewriting its manifest.
_EVERY_JOB = 5000


@dataclass(frozen=True)
class BatchProgress:
    """Where a batch stands: what a progress bar shows."""

    total: int
    done: int
    skipped: int
    running: int
    failed: int
    elapsed: float


@dataclass
class BatchResult:
    """What :func:`run_plan` did: counts, the failed jobs' ids and errors, the manifest.

    ``ok`` is true when no job failed.
    """

    manifest: Path
    total: int
    done: int = 0
    skipped: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0
    executor: str = ""

    @property
    def ok(self) -> bool:
        return not self.failed

    def summary(self) -> str:
        """One line: ``batch: 6 jobs: 5 done, 0 skipped, 1 failed (ID: error) in 12.3 s``."""
        failed = ""
        if self.failed:
            first_id, first_err = next(iter(self.failed.items()))
            more = f"; {len(self.failed) - 1} more" if len(self.failed) > 1 else ""
            failed = f" ({first_id}: {first_err}{more})"
        return (f"batch: {self.total} job{'s' if self.total != 1 else ''}: {self.done} done, "
                f"{self.skipped} skipped, {len(self.failed)} failed{failed} in "
                f"{self.seconds:.1f} s; manifest {self.manifest}")


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def outputs_match(entry: dict[str, Any], job: Job, outdir: Path) -> bool:
    """Whether a manifest record is of this job, done, and its files are on disk with
    the sizes and SHA-256 it records (every output of the job among them)."""
    if entry.get("status") != "done" or entry.get("spec") != job.spec:
        return False
    records = entry.get("outputs") or []
    names = {r.get("path") for r in records}
    if any((o.rstrip("/") + "/" if o.endswith("/") else o) not in names for o in job.outputs):
        return False
    root = outdir / job.id
    for r in records:
        p = root / str(r.get("path", ""))
        if not (p.is_dir() if str(r.get("path", "")).endswith("/") else p.is_file()):
            return False
        if p.is_file() and p.stat().st_size != r.get("size"):
            return False
        try:
            got = file_entry(root, r["path"])
        except OSError:
            return False
        if got["sha256"] != r.get("sha256") or got["size"] != r.get("size"):
            return False
    return True


@contextlib.contextmanager
def _locked(outdir: Path) -> Any:
    """One batch at a time in an output folder (an advisory lock on ``OUTDIR/.lock``)."""
    import fcntl

    fh = open(outdir / ".lock", "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError(param="outdir", value=str(outdir),
                              allowed="a folder no other batch is writing to") from None
        yield
    finally:
        fh.close()


def run_plan(plan: Plan, outdir: str | os.PathLike[str], *, executor: Any = "local",
             force: bool = False, workers: int | None = None, address: str | None = None,
             progress: Callable[[BatchProgress], None] | None = None) -> BatchResult:
    """Run every job of ``plan`` into ``outdir``; return what happened.

    Parameters
    ----------
    plan : Plan
        From :func:`leafwind.batch.load_plan` (checked whole already).
    outdir : path-like
        Each job's outputs go to ``outdir/<job id>/``; ``outdir/manifest.jsonl`` holds a
        record per job, rewritten whole after each job.
    executor : {"local", "ray"} or an executor object
        ``"local"``: a pool of processes here; ``"ray"``: a Ray cluster at ``address``
        (or a local Ray instance).
    force : bool
        Redo the jobs the manifest records as done (by default they are skipped when
        their files are still there with the recorded sizes and SHA-256).
    workers : int, optional
        Jobs at once (default: the cores, or what the Ray cluster fits, over the plan's
        ``resources.num_cpus``).
    progress : callable, optional
        Called with a :class:`BatchProgress` as jobs start and finish.

    Returns
    -------
    BatchResult
        A job that fails is tried again up to ``resources.retries`` times; one that
        still fails is recorded as ``failed`` with its error, and the others go on.

    Notes
    -----
    Ctrl-C (or SIGTERM) stops the workers, removes the running jobs' private folders,
    records them as ``pending`` and re-raises: every job folder is whole and the manifest
    is the last whole one. A rerun goes on where it stopped.
    """
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise ExportError(param="outdir", value=str(out), allowed="a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"cannot write {str(out)!r}: {exc.strerror or exc}") from None
    from leafwind._io import check_writable

    check_writable(out / MANIFEST)
    res = plan.resources
    ex = executor if not isinstance(executor, str) else make_executor(
        executor, address=address, workers=workers, num_cpus=res.num_cpus,
        num_gpus=res.num_gpus, max_retries=res.retries)
    with _locked(out):
        shutil.rmtree(out / PARTIAL, ignore_errors=True)  # left by a killed batch
        return _run(plan, out.resolve(), ex, force, progress)


def _run(plan: Plan, out: Path, ex: Any, force: bool,
         progress: Callable[[BatchProgress], None] | None) -> BatchResult:
    t0 = time.perf_counter()
    old = read_manifest(out / MANIFEST)
    manifest = Manifest(out / MANIFEST)
    result = BatchResult(out / MANIFEST, len(plan.jobs), executor=getattr(ex, "name", ""))
    todo: list[Job] = []
    for job in plan.jobs:
        prev = old.entries.get(job.id)
        if prev is not None and not force and outputs_match(prev, job, out):
            manifest.entries[job.id] = prev
            result.skipped += 1
            continue
        manifest.entries[job.id] = {"id": job.id, "index": job.index, "parameters": job.params,
                                    "status": "pending", "spec": job.spec,
                                    "settings": {"quality": job.quality,
                                                 "motion": job.motion,
                                                 "texture_size": job.texture_size},
                                    "outputs": [], "wall_time": None, "worker": None,
                                    "attempts": 0, "error": None}
        todo.append(job)
    for k, e in old.entries.items():  # jobs of an earlier plan stay recorded
        manifest.entries.setdefault(k, e)
    manifest.write()
    attempts: dict[str, int] = {}
    errors: dict[str, list[str]] = {}
    queue = list(todo)
    inflight: list[Any] = []

    def report() -> None:
        if progress is not None:
            progress(BatchProgress(len(plan.jobs), result.done, result.skipped,
                                   len(inflight), len(result.failed),
                                   time.perf_counter() - t0))

    retries = plan.resources.retries
    wrote = time.perf_counter()
    try:
        if queue:
            ex.start()
        report()
        while queue or inflight:
            while queue and len(inflight) < ex.workers:
                job = queue.pop(0)
                attempts[job.id] = attempts.get(job.id, 0) + 1
                inflight.append(ex.submit(job, run_job, job.to_dict(), str(out),
                                          gpu=job.renders))
                report()
            for task, value, crash in ex.wait(inflight, _POLL):
                inflight.remove(task)
                job = task.key
                ok = crash is None and value.get("ok")
                error = crash if crash is not None else value.get("error")
                e = manifest.entries[job.id]
                e["attempts"] = attempts[job.id]
                if ok:
                    e.update(status="done", outputs=value["outputs"],
                             wall_time=round(value["seconds"], 3), worker=value["worker"],
                             error=None, finished=_now(), executor=result.executor)
                    if errors.get(job.id):
                        e["errors"] = errors[job.id]
                    result.done += 1
                else:
                    errors.setdefault(job.id, []).append(str(error))
                    if attempts[job.id] <= retries:
                        queue.insert(0, job)
                        continue
                    e.update(status="failed", error=str(error), errors=errors[job.id],
                             worker=None if value is None else value.get("worker"),
                             wall_time=None if value is None else round(value["seconds"], 3),
                             finished=_now(), executor=result.executor)
                    result.failed[job.id] = str(error)
                if len(manifest) < _EVERY_JOB or time.perf_counter() - wrote > 2.0:
                    manifest.write()
                    wrote = time.perf_counter()
                report()
    except BaseException:
        _stop(ex, inflight)
        shutil.rmtree(out / PARTIAL, ignore_errors=True)
        for task in inflight:
            manifest.entries[task.key.id]["status"] = "pending"
        with contextlib.suppress(Exception):
            manifest.write()
        raise
    else:
        ex.close()
    manifest.write()
    shutil.rmtree(out / PARTIAL, ignore_errors=True)
    result.seconds = time.perf_counter() - t0
    return result


def _stop(ex: Any, inflight: list[Any]) -> None:
    cancel = getattr(ex, "cancel", None)
    with contextlib.suppress(BaseException):
        if cancel is not None:
            cancel(inflight)
        ex.stop()
