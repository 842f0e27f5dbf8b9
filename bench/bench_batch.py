"""Batches: the Ray executor's wall time against the local process pool, same plan.

``overhead`` rows: one plan (``JOBS`` jobs, each a short render and its poses on the
single-leaf example) run by the local pool and by a local Ray instance with the same
number of workers, in interleaved rounds after one warm-up round each (so both run on
warm workers: Ray keeps its worker processes, and the bench keeps the pool's), the
median round of each. ``x_local`` is Ray's time over the pool's: what the engine costs
next to the work (target ≤ 1.15). The Ray instance's start (once per cluster, not per
batch) is its own row.

``python -m bench.bench_batch --scaling`` (not part of ``python -m bench``): the same
kind of plan with ``--jobs`` jobs (default 4 × the cores) on 1, 2, 4, 8, ... workers
up to the cores (or ``--max-workers``), Ray and local, for a many-core or GPU machine:
``speedup`` is the 1-worker time over each, ``efficiency`` the speedup per worker.
On a GPU machine, set ``--size 1920x1080`` and ``--quality high`` so each job's work is
GPU work; every worker opens its own EGL context on the GPU.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from leafwind.batch import LocalExecutor, RayExecutor, load_plan, run_plan

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "single-leaf.toml"
JOBS = 6


def _plan(jobs: int, *, duration: float, size: str, quality: str):
    seeds = ", ".join(str(i) for i in range(jobs))
    text = (f'scene = "{EXAMPLE}"\noutputs = ["clip.mp4", "poses.npz"]\n'
            f'duration = {duration}\nfps = 30\nsize = "{size}"\nquality = "{quality}"\n'
            f"[sweep]\nseed = [{seeds}]\n")
    return load_plan(text=text)


class _KeptPool(LocalExecutor):
    """The local pool, kept between rounds like Ray's workers (closed by the bench)."""

    def close(self) -> None:
        pass

    def shutdown(self) -> None:
        super().close()


class _KeptRay(RayExecutor):
    def close(self) -> None:
        pass


def _time(plan, executor) -> float:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_plan(plan, Path(d) / "out", executor=executor)
        dt = time.perf_counter() - t0
    if not res.ok:
        raise RuntimeError(res.summary())
    return dt


def _ray_start(cpus: int) -> float:
    import ray

    t0 = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    return time.perf_counter() - t0


def run(quick: bool = False) -> list[dict]:
    import ray

    workers = min(2, os.cpu_count() or 1)
    plan = _plan(JOBS, duration=1.0, size="320x180", quality="normal")
    rounds = 2 if quick else 3
    started = _ray_start(workers)
    pool, rex = _KeptPool(workers), _KeptRay(workers=workers)
    try:
        times: dict[str, list[float]] = {"local": [], "ray": []}
        _time(plan, pool)  # warm-up: workers started, imports done
        _time(plan, rex)
        for _ in range(rounds):
            times["local"].append(_time(plan, pool))
            times["ray"].append(_time(plan, rex))
    finally:
        pool.shutdown()
        ray.shutdown()
    local, on_ray = statistics.median(times["local"]), statistics.median(times["ray"])
    common = {"bench": "batch", "jobs": JOBS, "workers": workers,
              "job": "1 s at 30 fps, 320x180 mp4 + poses.npz"}
    return [
        {**common, "case": "local", "s": local, "x_local": 1.0},
        {**common, "case": "ray", "s": on_ray, "x_local": on_ray / local},
        {"bench": "batch", "case": "ray_start", "s": started, "workers": workers},
    ]


def scaling(*, jobs: int, max_workers: int, size: str, quality: str, duration: float,
            executors: list[str]) -> list[dict]:
    import ray

    plan = _plan(jobs, duration=duration, size=size, quality=quality)
    counts = [1]
    while counts[-1] * 2 <= max_workers:
        counts.append(counts[-1] * 2)
    if counts[-1] != max_workers:
        counts.append(max_workers)
    rows = []
    if "ray" in executors:
        _ray_start(max_workers)
    try:
        for name in executors:
            base = None
            for w in counts:
                ex = _KeptPool(w) if name == "local" else _KeptRay(workers=w)
                _time(_plan(w, duration=duration, size=size, quality=quality), ex)  # warm
                dt = _time(plan, ex)
                if name == "local":
                    ex.shutdown()
                base = base or dt
                rows.append({"bench": "batch_scaling", "executor": name, "workers": w,
                             "jobs": jobs, "s": dt, "speedup": base / dt,
                             "efficiency": base / dt / w})
                print(json.dumps(rows[-1]), flush=True)
    finally:
        if "ray" in executors:
            ray.shutdown()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.bench_batch")
    ap.add_argument("--scaling", action="store_true",
                    help="workers 1, 2, 4, ... up to the cores (a many-core/GPU machine)")
    ap.add_argument("--jobs", type=int, default=None, help="jobs (default 4 × the cores)")
    ap.add_argument("--max-workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--size", default="640x360")
    ap.add_argument("--quality", default="normal")
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--executor", action="append", choices=["local", "ray"])
    ap.add_argument("--json", default="bench/results/batch.json")
    args = ap.parse_args()
    if args.scaling:
        rows = scaling(jobs=args.jobs or 4 * args.max_workers, max_workers=args.max_workers,
                       size=args.size, quality=args.quality, duration=args.duration,
                       executors=args.executor or ["local", "ray"])
    else:
        rows = run()
        for r in rows:
            print(json.dumps(r))
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
