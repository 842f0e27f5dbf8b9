"""Ctrl-C during a batch: the workers stop, no partial output is left, the manifest is
whole, and a rerun goes on where the batch stopped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from leafwind.batch import load_plan, read_manifest, run_plan

from .conftest import plan_text


def _records(path):
    try:
        text = path.read_text()
    except FileNotFoundError:
        return []
    return [json.loads(line) for line in text.splitlines()]  # never half a line


def _check_whole(out, n):
    """Every record parses, the jobs are done or pending, no temporaries, and every job
    folder holds all its outputs; returns the done ids."""
    records = {r["id"]: r for r in _records(out / "manifest.jsonl")}
    assert len(records) == n
    done = {k for k, r in records.items() if r["status"] == "done"}
    assert done and len(done) < n
    assert {r["status"] for r in records.values()} <= {"done", "pending"}
    assert not (out / ".partial").exists()
    leftovers = [p for p in out.rglob("*") if ".tmp" in p.name]
    assert not leftovers, leftovers
    for folder in (p for p in out.iterdir() if p.is_dir()):
        assert {"clip.mp4", "poses.npz", "scene.toml"} <= {p.name for p in folder.iterdir()}
    for k in done:
        for o in records[k]["outputs"]:
            assert (out / k / o["path"]).stat().st_size == o["size"]
    return done


@pytest.mark.slow  # a cancelled task kills its Ray worker: the next tests start cold ones
def test_ctrl_c_on_ray(ray_local, tmp_path):
    """SIGINT reaches the driver once a job is done: the running Ray tasks are cancelled,
    the manifest is whole, and a rerun does the rest."""
    plan = load_plan(text=plan_text(sweep="seed = [10, 11, 12, 13, 14, 15]"))
    out = tmp_path / "out"

    def on_progress(p):
        if p.done:
            signal.raise_signal(signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        run_plan(plan, out, executor="ray", workers=2, progress=on_progress)
    done = _check_whole(out, 6)
    res = run_plan(plan, out, executor="ray")
    assert (res.done, res.skipped, res.ok) == (6 - len(done), len(done), True)
    assert {r["status"] for r in read_manifest(out)} == {"done"}


@pytest.mark.parametrize("rerun", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_ctrl_c_leaves_the_manifest_whole(tmp_path, rerun, poll):
    """The CLI in its own process, the local executor, a real SIGINT."""
    plan = tmp_path / "plan.toml"
    plan.write_text(plan_text(sweep="seed = [0, 1, 2, 3]"))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "leafwind", "batch", str(plan), "-o",
                             str(out), "--workers", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    poll(lambda: any(r["status"] == "done" for r in _records(out / "manifest.jsonl")),
             what="a job done", proc=proc, timeout=120)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    done = _check_whole(out, 4)
    if not rerun:
        return
    rerun = subprocess.run([sys.executable, "-m", "leafwind", "batch", str(plan), "-o",
                            str(out), "--workers", "2"], capture_output=True, text=True,
                           env=env, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{4 - len(done)} done, {len(done)} skipped, 0 failed" in rerun.stdout
