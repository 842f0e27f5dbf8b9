"""Plans run on a local Ray instance: manifest, resume, retries and failures, split
renders equal to one-piece ones."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from leafwind.batch import load_plan, read_manifest, render_segments, run_plan
from leafwind.cli import main

from .conftest import EXAMPLE, plan_text

SWEEP = 'seed = [0, 1, 2]\n"wind.preset" = ["breeze", "gale"]'


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_six_jobs_on_ray_manifest_failure_retry_resume(ray_local, tmp_path, capsys):
    plan = tmp_path / "sweep.toml"
    plan.write_text(plan_text(sweep=SWEEP, extra="[resources]\nretries = 1",
                              outputs='["clip.mp4", "poster.png", "poses.npz"]'))
    out = tmp_path / "sweep"
    out.mkdir()
    blocked = "seed=1,wind.preset=gale"
    (out / blocked).write_text("in the way")  # this job cannot put its folder in place

    code = main(["batch", str(plan), "--executor", "ray"])
    captured = capsys.readouterr()
    assert code == 3, captured.err
    assert f"leafwind: job {blocked} failed (2 attempts)" in captured.err
    summary = captured.out.strip().splitlines()[-1]
    assert summary.startswith("batch: 6 jobs: 5 done, 0 skipped, 1 failed")

    lines = (out / "manifest.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    assert [r["id"] for r in records] == [j.id for j in load_plan(plan).jobs]
    for r in records:
        if r["id"] == blocked:
            assert r["status"] == "failed" and r["attempts"] == 2
            assert len(r["errors"]) == 2 and "in the way" in r["error"]
            continue
        assert r["status"] == "done" and r["attempts"] == 1 and r["worker"]
        assert r["settings"] == {"quality": "draft", "motion": "gpu", "texture_size": 512}
        assert r["wall_time"] > 0
        names = {o["path"]: o for o in r["outputs"]}
        assert set(names) == {"clip.mp4", "poster.png", "poses.npz", "scene.toml"}
        for name, o in names.items():
            f = out / r["id"] / name
            assert f.stat().st_size == o["size"] and _sha(f) == o["sha256"]
    assert not (out / ".partial").exists()

    # Each job's parameters reached its scene: its poses are those of that scene.
    from leafwind.scene import load_scene
    from leafwind.scene.poses_file import poses_arrays

    sc = load_scene(EXAMPLE).with_(seed=2, duration=0.2, fps=10.0,
                                   wind={"preset": "gale"})
    with np.load(out / "seed=2,wind.preset=gale" / "poses.npz") as z:
        np.testing.assert_array_equal(z["world"], poses_arrays(sc)["world"])
        world = z["world"]
    with np.load(out / "seed=0,wind.preset=gale" / "poses.npz") as z:
        assert not np.array_equal(z["world"], world)

    # A rerun redoes only the failed job once it can; then skips all.
    (out / blocked).unlink()
    before = {r["id"]: r["finished"] for r in records}
    code = main(["batch", str(plan), "--executor", "ray"])
    assert code == 0
    assert "5 skipped, 0 failed" in capsys.readouterr().out
    again = read_manifest(out)
    assert again[blocked]["status"] == "done"
    assert all(again[k]["finished"] == v for k, v in before.items() if k != blocked)
    res = run_plan(load_plan(plan), out, executor="ray")
    assert (res.done, res.skipped, res.ok) == (0, 6, True)

    # One job alone, from its folder's scene.toml: the same clip, byte for byte.
    job = out / "seed=1,wind.preset=breeze"
    assert main(["render", str(job / "scene.toml"), "-o", str(tmp_path / "again.mp4"),
                 "--quality", "draft"]) == 0
    assert _sha(tmp_path / "again.mp4") == _sha(job / "clip.mp4")


@pytest.mark.slow  # the six-job test above covers resume in make test
def test_resume_checks_every_hash_and_force_redoes(ray_local, tmp_path):
    """A changed file, or a frames folder that lost a frame, is no longer the manifest's:
    that job (only) is redone; --force redoes the plan's jobs, and a smaller plan into
    the same folder keeps the other jobs' records."""
    outputs = '["clip.mp4", "frames/", "poses.npz"]'
    plan = load_plan(text=plan_text(sweep="seed = [0, 1, 2]", outputs=outputs))
    out = tmp_path / "out"
    assert run_plan(plan, out, executor="ray").done == 3
    first = {r["id"]: r for r in read_manifest(out)}
    rec = first["seed=0"]
    frames = {o["path"]: o for o in rec["outputs"]}["frames/"]
    assert frames["files"] == 2
    assert frames["size"] == sum(p.stat().st_size for p in (out / "seed=0" / "frames").iterdir())
    clip = out / "seed=0" / "clip.mp4"
    clip.write_bytes(clip.read_bytes()[:-1] + b"\0")
    (out / "seed=2" / "frames" / "frame_00001.png").unlink()
    res = run_plan(plan, out, executor="ray")
    assert (res.done, res.skipped) == (2, 1)
    assert _sha(clip) == read_manifest(out)["seed=0"]["outputs"][0]["sha256"]
    assert (out / "seed=2" / "frames" / "frame_00001.png").is_file()
    one = load_plan(text=plan_text(sweep="seed = [1]", outputs=outputs))
    res = run_plan(one, out, executor="ray", force=True)
    assert (res.done, res.skipped) == (1, 0)
    m = read_manifest(out)
    assert len(m) == 3 and m["seed=1"]["finished"] > first["seed=1"]["finished"]


def test_split_frames_are_the_same_bytes(ray_local, tmp_path):
    """A frames folder rendered in 4 ranges on Ray is byte for byte the one-piece render."""
    from leafwind.render.job import render_video
    from leafwind.scene import load_scene

    scene = load_scene(EXAMPLE).with_(duration=0.8, fps=10.0)
    render_video(scene, str(tmp_path / "one") + "/", size=(64, 36), quality="draft")
    res = render_segments(scene, str(tmp_path / "four") + "/", segments=4, executor="ray",
                          size=(64, 36), quality="draft")
    assert res.frames == 8 and res.segments == 4
    one = sorted(p.name for p in (tmp_path / "one").iterdir())
    four = sorted(p.name for p in (tmp_path / "four").iterdir())
    assert one == four == [f"frame_{i:05d}.png" for i in range(8)]
    for name in one:
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "four" / name).read_bytes()
    # the frames move: a split that shuffled or repeated ranges would show here
    assert (tmp_path / "one" / one[0]).read_bytes() != (tmp_path / "one" / one[-1]).read_bytes()
    assert not [p for p in tmp_path.iterdir() if p.name not in ("one", "four")]


def _decoded(path: Path, size: tuple[int, int]) -> np.ndarray:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    next(reader)  # the stream's metadata
    w, h = size
    return np.array([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader])


def _timestamps(path: Path) -> list[float]:
    """Every frame's presentation time, as ffmpeg decodes the file."""
    import re
    import subprocess

    import imageio_ffmpeg

    err = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path),
                          "-vf", "showinfo", "-f", "null", "-"],
                         capture_output=True, text=True, check=True).stderr
    return [float(t) for t in re.findall(r"pts_time:\s*([-\d.]+)", err)]


# 256x144 at quality "high" (crf 16). On the grass ground's fine texture a one-piece
# encode is itself only ~40 dB from its own frames (yuv420 chroma), and two encodes differ
# by the sum of their coding noise (~44-45 dB), so a fixed 45 dB cannot be the test;
# the contract is about the split: its frames as close to the single-process render's
# frames as the one-piece encode's are.
@pytest.mark.slow
def test_split_mp4_matches_one_piece(ray_local, tmp_path):
    """4 closed-GOP segments joined without re-encoding: every frame at its time, the
    pixels within encoder noise of the single-process render: every frame's PSNR against
    the rendered frames within 1 dB of the one-piece encode's, 0.5 dB on average."""
    from PIL import Image

    from leafwind.render.job import render_video
    from leafwind.scene import load_scene

    size, fps, n = (256, 144), 24.0, 24
    scene = load_scene(EXAMPLE).with_(duration=n / fps, fps=fps)
    render_video(scene, str(tmp_path / "raw") + "/", size=size)
    render_video(scene, tmp_path / "one.mp4", size=size, quality="high")
    render_segments(scene, tmp_path / "four.mp4", segments=4, executor="ray", size=size,
                    quality="high", poster=tmp_path / "poster.png")
    t_one, t_four = _timestamps(tmp_path / "one.mp4"), _timestamps(tmp_path / "four.mp4")
    assert len(t_four) == n and t_four == t_one
    np.testing.assert_allclose(t_four, np.arange(n) / fps, atol=1e-6)
    raw = np.array([np.asarray(Image.open(tmp_path / "raw" / f"frame_{i:05d}.png"))[..., :3]
                    for i in range(n)], dtype=np.float64)

    def psnr(x: np.ndarray) -> np.ndarray:
        mse = ((x - raw) ** 2).mean(axis=(1, 2, 3))
        return 10 * np.log10(255.0**2 / np.maximum(mse, 1e-12))

    a = _decoded(tmp_path / "one.mp4", size).astype(np.float64)
    b = _decoded(tmp_path / "four.mp4", size).astype(np.float64)
    p_one, p_four = psnr(a), psnr(b)
    # The split adds no noise of its own: each frame as close to the render as the
    # one-piece encode's (yuv420 on the grass texture holds both near 40 dB here).
    assert p_four.mean() >= p_one.mean() - 0.5, (p_one.round(1), p_four.round(1))
    assert np.all(p_four >= p_one - 1.0), (p_one.round(1), p_four.round(1))
    assert p_four.min() >= 35.0, p_four.round(1)
    # and the frames are not all one picture: the leaf moves
    assert ((a[0] - a[-1]) ** 2).mean() > 1.0
    from PIL import Image

    poster = np.asarray(Image.open(tmp_path / "poster.png"), dtype=np.float64)
    assert 10 * np.log10(255.0**2 / max(((poster - a[n // 2]) ** 2).mean(), 1e-12)) > 35
