"""The render job's files: mp4 decodes right, killed renders leave nothing, bad input."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio
import numpy as np
import pytest

from leafwind.cli import main
from leafwind.export.video import open_sink

ROOT = Path(__file__).resolve().parents[2]


def test_mp4_decodes_with_size_count_duration(tmp_path, gl):
    out = tmp_path / "a.mp4"
    assert main(["render", "-o", str(out), "--duration", "1", "--fps", "12",
                 "--size", "96x64", "--quality", "draft"]) == 0
    r = imageio.get_reader(out)
    meta = r.get_meta_data()
    assert tuple(meta["size"]) == (96, 64)
    assert meta["fps"] == pytest.approx(12)
    assert r.count_frames() == 12
    assert meta["duration"] == pytest.approx(1.0, abs=0.1)
    frame = r.get_data(0)
    assert frame.shape == (64, 96, 3) and frame.std() > 3


def test_gif_and_frames(tmp_path, gl):
    gif = tmp_path / "a.gif"
    assert main(["render", "-o", str(gif), "--duration", "0.25", "--fps", "8",
                 "--size", "64x48", "--quality", "draft"]) == 0
    assert gif.read_bytes()[:3] == b"GIF"
    folder = tmp_path / "frames"
    assert main(["render", "-o", str(folder) + "/", "--duration", "0.25", "--fps", "8",
                 "--size", "64x48", "--quality", "draft"]) == 0
    assert sorted(p.name for p in folder.iterdir()) == [f"frame_{i:05d}.png" for i in range(2)]


@pytest.mark.parametrize("args", [
    ["--size", "12x9"], ["--size", "big"], ["--duration", "-1"], ["--quality", "ultra"],
    ["--motion", "magic"], ["-o", "x.avi"], ["no-such-scene.toml"],
])
def test_bad_input_one_line_exit_1_nothing_written(tmp_path, capsys, args, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["render", *args]
    if "-o" not in args:
        argv += ["-o", "out.mp4"]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("leafwind: error:") and "\n" not in err
    assert list(tmp_path.iterdir()) == []


def test_sink_failure_keeps_old_file(tmp_path):
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError), open_sink(out, (32, 32), 10) as sink:
        sink.write(np.zeros((32, 32, 3), np.uint8))
        raise RuntimeError("boom")
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_killed_render_leaves_no_file_and_keeps_old(tmp_path, gl, poll):
    out = tmp_path / "k.mp4"
    out.write_bytes(b"previous")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "leafwind", "render", "-o", str(out), "--duration", "60",
         "--size", "160x120", "--quality", "draft"],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def encoding():  # the temporary file has data: rendering and encoding are under way
        for p in tmp_path.iterdir():
            try:  # the output check's probe file comes and goes beside it
                if p.name.startswith(".k.mp4.") and p.stat().st_size > 0:
                    return True
            except FileNotFoundError:
                continue
        return False

    poll(encoding, what="the encoder writes the temporary file", proc=proc)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode == 130
    assert out.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.mp4"]


def test_import_leafwind_does_not_import_moderngl():
    code = ("import sys, leafwind, leafwind.cli, leafwind.export.video; "
            "assert 'moderngl' not in sys.modules, 'moderngl imported'; "
            "assert 'imageio_ffmpeg' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_render_says_when_gpu_motion_falls_back(tmp_path, gl, capsys, monkeypatch):
    from leafwind.render import Renderer

    out = tmp_path / "frames"
    args = ["render", "-o", str(out) + "/", "--duration", "0.1", "--fps", "10",
            "--size", "32x32", "--quality", "draft"]
    assert main(args) == 0
    assert "note:" not in capsys.readouterr().out
    monkeypatch.setattr(Renderer, "_gpu_unsupported", lambda self: "a test rig")
    assert main(args) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("note:")]
    assert lines == ["note: GPU motion cannot pose this rig (a test rig); used CPU motion"]
    assert main([*args, "--motion", "cpu"]) == 0  # asked for: nothing to say
    assert "note:" not in capsys.readouterr().out


def _children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(d.name))
    return kids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SCHED_BATCH is Linux's")
def test_encoder_runs_batch_and_the_caller_does_not(tmp_path):
    before = set(_children(os.getpid()))
    caller = os.sched_getscheduler(0)
    frame = np.zeros((360, 640, 3), np.uint8)
    with open_sink(tmp_path / "b.mp4", (640, 360), 10) as sink:
        for _ in range(4):
            sink.write(frame)
        ffmpeg = [p for p in _children(os.getpid()) if p not in before]
        assert len(ffmpeg) == 1
        # Wait (bounded) until ffmpeg has read the frames and started its encoder threads.
        deadline = time.time() + 20
        policies: dict[int, int] = {}
        while time.time() < deadline:
            policies = {}
            for t in Path(f"/proc/{ffmpeg[0]}/task").iterdir():
                try:
                    policies[int(t.name)] = os.sched_getscheduler(int(t.name))
                except ProcessLookupError:  # a thread that just ended
                    continue
            if len(policies) > 1:
                break
            time.sleep(0.05)
        assert len(policies) > 1  # x264 and ffmpeg's own threads, not just the main one
        assert set(policies.values()) == {os.SCHED_BATCH}
        # Only the writer thread changed: the caller's threads (the renderer's) did not.
        assert os.sched_getscheduler(0) == caller != os.SCHED_BATCH
        sink.write(frame)
    assert imageio.get_reader(tmp_path / "b.mp4").count_frames() == 5


def test_encoder_that_cannot_start_is_an_error_and_writes_nothing(tmp_path, monkeypatch):
    import imageio_ffmpeg

    from leafwind.errors import ExportError

    def broken(*args, **kwargs):
        raise OSError(2, "No such file or directory")
        yield  # a generator, like imageio_ffmpeg.write_frames

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", broken)
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    with pytest.raises(ExportError, match=r"cannot write .*v\.mp4.*No such file"):
        with open_sink(out, (32, 32), 10):
            pass
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
