"""One job, run where a worker runs it: the outputs made in a private folder, then put
in place as a whole (``OUTDIR/<id>/``), then hashed for the manifest.

A job never leaves half its outputs: it writes into ``OUTDIR/.partial/<id>.<token>/``
and renames that folder onto ``OUTDIR/<id>/`` at the end (an earlier folder of that id
is moved aside first and removed after). A worker killed mid-job leaves only its
``.partial`` folder, which the next run of the plan removes.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import shutil
import socket
import time
import traceback
from pathlib import Path
from typing import Any

from leafwind._io import replace_folder

__all__ = ["PARTIAL", "file_entry", "run_job", "worker_name"]

#: The folder under OUTDIR where jobs make their outputs before they are put in place.
PARTIAL = ".partial"


def worker_name() -> str:
    """``host:pid`` of this process (and the Ray node's address where Ray runs it)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_entry(root: Path, name: str) -> dict[str, Any]:
    """The manifest's record of one output, ``name`` relative to the job folder ``root``:
    ``{"path", "size", "sha256"}``; a folder (``frames/``) is one record whose
    ``sha256`` hashes the sorted list of its files' names and hashes, with ``files``
    their count."""
    p = root / name
    if name.endswith("/") or p.is_dir():
        listing = []
        total = 0
        for f in sorted(p.rglob("*")):
            if f.is_file():
                listing.append(f"{f.relative_to(p).as_posix()} {_sha256(f)}\n")
                total += f.stat().st_size
        digest = hashlib.sha256("".join(listing).encode()).hexdigest()
        return {"path": name.rstrip("/") + "/", "size": total, "sha256": digest,
                "files": len(listing)}
    return {"path": name, "size": p.stat().st_size, "sha256": _sha256(p)}


def _make_outputs(job: dict[str, Any], folder: Path) -> None:
    from leafwind.batch._plan import JOB_SCENE, Job, job_scene, job_scene_text, output_kind

    j = Job(**{**job, "outputs": tuple(job["outputs"])})
    scene = job_scene(j)
    (folder / JOB_SCENE).write_text(job_scene_text(j), "utf-8")
    poster = next((o for o in j.outputs if output_kind(o) == "poster"), None)
    videos = [o for o in j.outputs if output_kind(o) in ("video", "frames")]
    if videos or poster is not None:
        from leafwind.render.job import render_video

        for i, o in enumerate(videos):
            # A str ending in "/" for frames: Path() would drop the slash.
            target = str(folder / o) + ("/" if o.endswith("/") else "")
            render_video(scene, target, quality=j.quality, motion=j.motion,
                         poster=None if i or poster is None else str(folder / poster))
        if not videos and poster is not None:
            _poster_only(scene, folder / poster, j)
    for o in j.outputs:
        kind = output_kind(o)
        if kind == "poses":
            from leafwind.scene.poses_file import write_poses_streamed

            write_poses_streamed(folder / o, scene)
        elif kind == "export":
            from leafwind.export.cli_support import exporter

            save = exporter(folder / o)
            save(folder / o, scene, texture_resolution=j.texture_size)


def _poster_only(scene: Any, path: Path, job: Any) -> None:
    """The middle frame alone, as ``leafwind render --poster`` writes it."""
    from leafwind.render.job import prepare_render

    # A one-frame PNG render at the middle of the clip: the poster of the same render.
    cfg = scene.config
    n = max(1, round(cfg.duration * cfg.fps))
    with prepare_render(scene, str(path.parent / ".poster-frames/"), quality=job.quality,
                        motion=job.motion) as rj:
        frame = rj.renderer.render(min(n - 1, max(0, round(cfg.duration * 0.5 * cfg.fps)))
                                   / cfg.fps)
    from leafwind.render.job import _write_png

    _write_png(path, path, frame)


def run_job(job: dict[str, Any], outdir: str) -> dict[str, Any]:
    """Run one job (a :meth:`~leafwind.batch.Job.to_dict`) into ``outdir``; never raise.

    Returns ``{"id", "ok", "outputs", "seconds", "worker", "error"}``: ``outputs`` the
    manifest records of every file in the job's folder (:func:`file_entry`), ``error``
    one line (``ExportError: cannot write ...``) when ``ok`` is false.
    """
    t0 = time.perf_counter()
    out = Path(outdir)
    target = out / job["id"]
    folder = out / PARTIAL / f"{job['id']}.{os.getpid()}-{secrets.token_hex(4)}"
    result: dict[str, Any] = {"id": job["id"], "ok": False, "outputs": [],
                              "worker": worker_name(), "error": None}
    try:
        folder.mkdir(parents=True)
        try:
            _make_outputs(job, folder)
            shutil.rmtree(folder / ".poster-frames", ignore_errors=True)
            replace_folder(folder, target)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        names = [o for o in job["outputs"]]
        extra = sorted(p.name + ("/" if p.is_dir() else "") for p in target.iterdir()
                       if p.name not in {n.rstrip("/") for n in names})
        result["outputs"] = [file_entry(target, n) for n in [*names, *extra]]
        result["ok"] = True
    except Exception as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        result["error"] = f"{type(exc).__name__}: {text}"
        if os.environ.get("LEAFWIND_BATCH_DEBUG"):
            result["traceback"] = traceback.format_exc()
    result["seconds"] = time.perf_counter() - t0
    return result
