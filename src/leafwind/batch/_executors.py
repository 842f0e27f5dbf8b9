"""Where jobs run: a pool of processes on this machine, or a Ray cluster.

Both take plain functions of plain data (a job's table, a frame range) and give their
results back as they finish; the plan's runner (:mod:`leafwind.batch._run`) owns the
order, the retries of failed jobs and the manifest. An executor knows how to start, to
wait for the next result and to stop everything at once (Ctrl-C).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from leafwind.errors import LeafwindError

__all__ = ["EXECUTORS", "LocalExecutor", "RayExecutor", "make_executor"]

#: The executors ``--executor`` takes.
EXECUTORS = ("local", "ray")
_RAY_INSTALL = "pip install 'leafwind[cluster]'"


class ExecutorError(LeafwindError):
    """An executor cannot start (Ray missing, no cluster at the address)."""


@dataclass
class Task:
    """A submitted call: its key (the caller's), the engine's handle."""

    key: Any
    handle: Any


def _worker_init(threads: int) -> None:
    # Ctrl-C in the terminal reaches the whole process group: the driver alone decides
    # what to do (stop the workers, clean up), so the workers ignore it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if threads > 0:
        os.environ.setdefault("LP_NUM_THREADS", str(threads))


class LocalExecutor:
    """A pool of ``workers`` processes on this machine (``spawn``: each its own
    interpreter and, once it renders, its own GL context).

    Parameters
    ----------
    workers : int, optional
        Processes (default: the machine's cores divided by ``num_cpus``, at least 1).
    num_cpus : float
        Cores each job may use: llvmpipe is given as many threads (``LP_NUM_THREADS``,
        where not set already).
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, num_cpus: float = 1.0) -> None:
        cores = os.cpu_count() or 1
        self.workers = max(1, int(workers if workers is not None else cores // max(
            1, int(num_cpus))))
        self._threads = max(1, int(num_cpus))
        self._pool: cf.ProcessPoolExecutor | None = None

    def start(self) -> None:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_worker_init, initargs=(self._threads,))

    def describe(self) -> str:
        return f"local pool of {self.workers} process{'es' if self.workers != 1 else ''}"

    def submit(self, key: Any, fn: Callable[..., Any], *args: Any, gpu: bool = False
               ) -> Task:
        self.start()
        assert self._pool is not None
        return Task(key, self._pool.submit(fn, *args))

    def wait(self, tasks: list[Task], timeout: float | None) -> list[tuple[Task, Any, str | None]]:
        """The tasks finished within ``timeout`` s: ``(task, result, None)``, or
        ``(task, None, error)`` for one whose worker died."""
        by = {t.handle: t for t in tasks}
        done, _ = cf.wait(list(by), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out = []
        for f in done:
            try:
                out.append((by[f], f.result(), None))
            except Exception as exc:  # a worker that died (BrokenProcessPool), a pickle error
                out.append((by[f], None, f"{type(exc).__name__}: {exc}"))
                if isinstance(exc, cf.process.BrokenProcessPool):
                    self._restart()
        return out

    def _restart(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def stop(self) -> None:
        """Stop every worker now (their jobs' private folders are left to the caller)."""
        pool = self._pool
        if pool is None:
            return
        kill = getattr(pool, "terminate_workers", None)  # Python 3.14
        if kill is not None:
            kill()
        else:
            for p in list((getattr(pool, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):
                    p.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ExecutorError(f"the ray executor needs Ray: {_RAY_INSTALL}") from None
    return ray


class RayExecutor:
    """Jobs as Ray tasks, on a running cluster (``address``) or a local Ray instance.

    Each task asks Ray for ``num_cpus`` cores (llvmpipe is given as many threads) and,
    for a job that renders, ``num_gpus`` GPUs: ``"auto"`` is one where the cluster has
    GPUs, none where it has not. A task whose worker process or node dies is retried by
    Ray (``max_retries``); a job that fails is retried by the plan's runner, which
    records each attempt's error.

    Parameters
    ----------
    address : str, optional
        ``"auto"`` (the cluster this machine belongs to), ``"ray://HOST:10001"`` (Ray
        Client), ``"HOST:6379"``; None: a cluster named by ``RAY_ADDRESS``, else a new
        local instance (stopped at :meth:`close`).
    workers : int, optional
        At most this many tasks in flight (default: as many as the cluster fits).
    num_cpus, num_gpus : float, "auto"
        Per task, as above.
    max_retries : int
        Ray's retries of a task whose worker died.
    init_kwargs : dict, optional
        More keywords for ``ray.init`` (``num_cpus`` of a local instance, ...).

    References
    ----------
    P. Moritz, R. Nishihara, S. Wang et al., "Ray: A Distributed Framework for Emerging
    AI Applications", OSDI 2018: the task model (stateless remote functions, scheduled by
    their resource demands, re-executed when a worker fails) this executor relies on.
    """

    name = "ray"

    def __init__(self, address: str | None = None, *, workers: int | None = None,
                 num_cpus: float = 1.0, num_gpus: float | str = "auto",
                 max_retries: int = 2, init_kwargs: dict[str, Any] | None = None) -> None:
        self.address = address
        self.num_cpus = float(num_cpus)
        self.num_gpus = num_gpus
        self.max_retries = int(max_retries)
        self.init_kwargs = dict(init_kwargs or {})
        self._workers = workers
        self._started_here = False
        self._remote: dict[Any, Any] = {}
        self._gpus = 0.0

    def start(self) -> None:
        ray = _ray()
        if not ray.is_initialized():
            address = self.address or os.environ.get("RAY_ADDRESS") or None
            # Ray Client (ray://) takes none of a local driver's settings.
            kw: dict[str, Any] = {} if str(address or "").startswith("ray://") else {
                "include_dashboard": False, "log_to_driver": False,
                "configure_logging": False}
            kw.update(self.init_kwargs)
            try:
                ray.init(address=address, **kw)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ExecutorError(param="address", value=address,
                                    allowed=f"a running Ray cluster ({_one(exc)}); start "
                                            f"one with `ray start --head`") from None
            self._started_here = True
        res = ray.cluster_resources()
        self._gpus = float(res.get("GPU", 0.0))
        self._cpus = float(res.get("CPU", 1.0))

    @property
    def workers(self) -> int:
        if self._workers is not None:
            return max(1, int(self._workers))
        return max(1, int(getattr(self, "_cpus", 1.0) // max(self.num_cpus, 1e-9)))

    def describe(self) -> str:
        gpu = f", {self._gpus:g} GPUs" if self._gpus else ""
        return (f"Ray, {getattr(self, '_cpus', 0):g} CPUs{gpu}, at most {self.workers} "
                f"jobs at once")

    def gpus_for(self, renders: bool) -> float:
        """GPUs a task asks for: ``num_gpus``, or for ``"auto"`` one per rendering task
        where the cluster has any."""
        if self.num_gpus == "auto":
            return 1.0 if renders and self._gpus > 0 else 0.0
        return float(self.num_gpus)

    def submit(self, key: Any, fn: Callable[..., Any], *args: Any, gpu: bool = False
               ) -> Task:
        ray = _ray()
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = ray.remote(fn)
        threads = str(max(1, int(self.num_cpus)))
        opts = {"num_cpus": self.num_cpus, "num_gpus": self.gpus_for(gpu),
                "max_retries": self.max_retries, "retry_exceptions": False,
                "runtime_env": {"env_vars": {"LP_NUM_THREADS": threads}}}
        return Task(key, remote.options(**opts).remote(*args))

    def wait(self, tasks: list[Task], timeout: float | None) -> list[tuple[Task, Any, str | None]]:
        ray = _ray()
        by = {t.handle: t for t in tasks}
        ready, _ = ray.wait(list(by), num_returns=1, timeout=timeout)
        out = []
        for ref in ready:
            try:
                out.append((by[ref], ray.get(ref), None))
            except Exception as exc:  # the worker died past its retries, or was cancelled
                cause = getattr(exc, "cause", None)  # a RayTaskError: the task's own error
                shown = cause if isinstance(cause, BaseException) else exc
                out.append((by[ref], None, f"{type(shown).__name__}: {_one(shown)}"))
        return out

    def cancel(self, tasks: list[Task]) -> None:
        ray = _ray()
        for t in tasks:
            with contextlib.suppress(Exception):
                ray.cancel(t.handle, force=True)

    def stop(self) -> None:
        self.close()

    def close(self) -> None:
        if self._started_here:
            _ray().shutdown()
            self._started_here = False


def _one(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 300 else text[:297] + "..."


def _probe(address: str | None, timeout: float = 3.0) -> None:
    """Refuse a ``HOST:PORT`` (or ``ray://HOST:PORT``) where nothing listens, at once:
    ``ray.init`` would retry for minutes."""
    import socket

    if not address or address == "auto":
        return
    text = address.removeprefix("ray://")
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise ExecutorError(param="address", value=address,
                            allowed="auto, HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise ExecutorError(param="address", value=address,
                            allowed=f"the address of a running Ray cluster (nothing answers "
                                    f"there: {exc.strerror or exc}); start one with "
                                    f"`ray start --head`") from None


def make_executor(name: str = "local", *, address: str | None = None,
                  workers: int | None = None, num_cpus: float = 1.0,
                  num_gpus: float | str = "auto", max_retries: int = 2) -> Any:
    """The executor of this name (``"local"`` or ``"ray"``), not yet started."""
    if name not in EXECUTORS:
        raise ExecutorError(param="executor", value=name,
                            allowed="one of " + ", ".join(map(repr, EXECUTORS)))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ExecutorError(param="workers", value=workers, allowed="an integer ≥ 1")
    if name == "local":
        if address is not None:
            raise ExecutorError(param="address", value=address,
                                allowed="only with the ray executor (--executor ray)")
        return LocalExecutor(workers, num_cpus=num_cpus)
    _ray()  # the install line now, before any work
    _probe(address)
    return RayExecutor(address, workers=workers, num_cpus=num_cpus, num_gpus=num_gpus,
                       max_retries=max_retries)
