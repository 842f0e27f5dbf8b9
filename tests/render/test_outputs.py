"""leafwind render's outputs: folders never lose user files, every path is checked before
work, video + poster appear together or not at all, the scene's [output] path, one-line
errors, and a summary that says what was written."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from leafwind.cli import main
from leafwind.errors import ExportError
from leafwind.export.video import check_output, open_sink, output_format

FAST = ["--duration", "0.2", "--fps", "10", "--size", "32x32", "--quality", "draft"]


def _tree(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(root.rglob("*"))}


def _one_error_line(capsys) -> str:
    cap = capsys.readouterr()
    assert cap.err.startswith("leafwind: error: ") and cap.err.count("\n") == 1, cap.err
    return cap.err


def _frames(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("frame_"))


# --------------------------------------------------------------- folder output
def test_folder_output_keeps_the_users_files(tmp_path, gl, monkeypatch):
    user = tmp_path / "userdir"
    user.mkdir()
    (user / "notes.txt").write_text("precious")
    (user / "frame_notes.txt").write_text("not a frame leafwind writes")
    (user / "frame_00001.png").write_bytes(b"old frame")
    (user / "frame_00007.png").write_bytes(b"stale frame of a longer render")
    monkeypatch.chdir(tmp_path)
    assert main(["render", "-o", "userdir", *FAST]) == 0  # an existing folder, no slash
    assert (user / "notes.txt").read_text() == "precious"
    assert (user / "frame_notes.txt").exists()
    assert _frames(user) == ["frame_00000.png", "frame_00001.png", "frame_notes.txt"]
    assert (user / "frame_00001.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["userdir"]  # no temp folder left
    assert sorted(p.name for p in user.iterdir() if p.name.startswith(".")) == []


def test_folder_output_relative_to_the_cwd_keeps_the_cwd(tmp_path, gl, monkeypatch):
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    (cwd / "mine.txt").write_text("keep")
    monkeypatch.chdir(cwd)
    assert main(["render", "-o", "../b", *FAST]) == 0
    assert (cwd / "mine.txt").read_text() == "keep"
    assert _frames(cwd) == ["frame_00000.png", "frame_00001.png"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]


def test_new_folder_gets_the_umasks_mode(tmp_path, gl):
    old = os.umask(0o022)
    try:
        assert main(["render", "-o", str(tmp_path / "new" / "frames") + "/", *FAST]) == 0
    finally:
        os.umask(old)
    for p in (tmp_path / "new", tmp_path / "new" / "frames"):
        assert stat.S_IMODE(p.stat().st_mode) == 0o755
    png = tmp_path / "new" / "frames" / "frame_00000.png"
    assert stat.S_IMODE(png.stat().st_mode) == 0o644


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_interrupted_folder_render_leaves_old_frames(tmp_path, exc):
    folder = tmp_path / "frames"
    folder.mkdir()
    (folder / "frame_00000.png").write_bytes(b"old 0")
    (folder / "frame_00001.png").write_bytes(b"old 1")
    before = _tree(tmp_path)
    with pytest.raises(exc), open_sink(folder, (32, 32), 10) as sink:
        for _ in range(3):
            sink.write(np.zeros((32, 32, 3), np.uint8))
        raise exc()
    assert _tree(tmp_path) == before


def test_interrupted_render_to_a_new_folder_creates_nothing(tmp_path, gl):
    from leafwind.render.job import render_video
    from leafwind.scene import Scene

    def stop(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_video(Scene.default(), str(tmp_path / "f") + "/", duration=0.5, fps=10,
                     size=(32, 32), quality="draft", progress=stop)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------- which output
@pytest.mark.parametrize(("name", "fmt"), [
    ("a.mp4", "mp4"), ("a.MOV", "mp4"), ("a.gif", "gif"), ("frames/", "frames"),
    ("new/deeper/", "frames"), ("existing", "frames"), ("existing.d", "frames"),
])
def test_output_format(tmp_path, monkeypatch, name, fmt):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing").mkdir()
    (tmp_path / "existing.d").mkdir()
    assert output_format(name) == fmt
    assert check_output(name) == fmt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing", "existing.d"]


def test_an_image_output_points_to_poster_and_frames(tmp_path):
    with pytest.raises(ExportError, match=r"got '.*still\.png'; .*--poster still\.png.*frames/"):
        output_format(str(tmp_path / "still.png"))
    assert list(tmp_path.iterdir()) == []


def test_folder_target_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(ExportError, match=r"cannot write .*f/'"):
        check_output(str(tmp_path / "f") + "/")


# ------------------------------------------------------- bad input: one line
def _bad_scene(tmp_path: Path, name: str, text: str) -> str:
    (tmp_path / name).write_text(text)
    return name


@pytest.mark.parametrize(("args", "says"), [
    (["--duration", "-1"], "duration"), (["--duration", "0"], "duration"),
    (["--fps", "0"], "fps"), (["--quality", "ultra"], "quality"),
    (["--motion", "foo"], "motion"), (["--poster", "p.jpg"], "--poster"),
    (["--size", "65x37"], "even"),
    (["--poster", "d.png"], "cannot write 'd.png'"),      # a folder named like a PNG
    (["-o", "r"], "frames/"),                            # no suffix, not a folder
    (["-o", "d.mp4"], "cannot write 'd.mp4'"),            # a folder named like a video
    (["-o", "d.gif"], "cannot write 'd.gif'"),
    (["-o", "notes.txt/"], "cannot write 'notes.txt/'"),  # a file asked to be a folder
    (["-o", "notes.txt/x.mp4"], "'notes.txt' is not a folder"),  # parent is a file
    (["--poster", "notes.txt/p.png"], "is not a folder"),
    (["-o", "x.avi"], "x.avi"),
    (["cam.toml"], "camera"),
    (["outline.toml"], "outline"),
])
def test_bad_input_one_line_nothing_written_old_files_kept(tmp_path, capsys, monkeypatch,
                                                           gl, args, says):
    monkeypatch.chdir(tmp_path)
    for d in ("d.png", "d.mp4", "d.gif"):
        (tmp_path / d).mkdir()
    (tmp_path / "notes.txt").write_text("precious")
    (tmp_path / "out.mp4").write_bytes(b"old video")
    (tmp_path / "old.png").write_bytes(b"old poster")
    _bad_scene(tmp_path, "cam.toml", "[camera]\nposition = [0, 0, 0]\ntarget = [0, 0, 0]\n")
    _bad_scene(tmp_path, "outline.toml", '[leaf]\noutline = "two.csv"\n')
    (tmp_path / "two.csv").write_text("0,0\n1,1\n")
    before = _tree(tmp_path)
    argv = ["render", "--size", "32x32", "--duration", "0.2", *args]
    if "-o" not in args:
        argv += ["-o", "out.mp4"]
    assert main(argv) == 1
    assert says in _one_error_line(capsys)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("out", ["/proc/leafwind-test.mp4", "/proc/leafwind-test/"])
def test_unwritable_place_is_one_line(capsys, out, gl):
    assert main(["render", "-o", out, *FAST]) == 1
    assert f"cannot write '{out}'" in _one_error_line(capsys)


def test_successful_render_writes_nothing_to_a_non_tty_stderr(tmp_path, capsys, gl):
    assert main(["render", "-o", str(tmp_path / "a.mp4"), *FAST]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert cap.out.startswith(f"wrote {tmp_path / 'a.mp4'} (2 frames, 32x32, 10 fps)")


# ------------------------------------------------------------ video + poster
def test_late_failure_leaves_neither_video_nor_poster(tmp_path, gl, monkeypatch, capsys):
    from leafwind.render import Renderer

    (tmp_path / "v.mp4").write_bytes(b"old video")
    (tmp_path / "p.png").write_bytes(b"old poster")
    before = _tree(tmp_path)
    real = Renderer.render

    def render(self, t, *a, **k):
        if t > 0.35:  # after the poster frame (0.25 s)
            raise ExportError("disk full (test)")
        return real(self, t, *a, **k)

    monkeypatch.setattr(Renderer, "render", render)
    argv = ["render", "-o", str(tmp_path / "v.mp4"), "--poster", str(tmp_path / "p.png"),
            "--duration", "0.5", "--fps", "10", "--size", "32x32", "--quality", "draft"]
    assert main(argv) == 1
    assert "disk full" in _one_error_line(capsys)
    assert _tree(tmp_path) == before
    monkeypatch.setattr(Renderer, "render", real)
    assert main(argv) == 0
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "v.mp4").stat().st_size > 100


# ------------------------------------------------------------- [output] path
def test_scene_output_path_is_used_relative_to_the_scene_file(tmp_path, gl, monkeypatch,
                                                              capsys):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "s.toml").write_text('duration = 0.2\nfps = 10\n[output]\npath = "foo.mp4"\n'
                                   "width = 32\nheight = 32\n")
    (scenes / "f.toml").write_text('duration = 0.2\nfps = 10\n[output]\npath = "fr/"\n'
                                   "width = 32\nheight = 32\n")
    monkeypatch.chdir(tmp_path)
    assert main(["render", "scenes/s.toml", "--quality", "draft"]) == 0
    assert (scenes / "foo.mp4").stat().st_size > 100
    assert "wrote scenes/foo.mp4 (2 frames, 32x32, 10 fps)" in capsys.readouterr().out
    assert main(["render", "scenes/f.toml", "--quality", "draft"]) == 0
    assert _frames(scenes / "fr") == ["frame_00000.png", "frame_00001.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenes"]
    assert main(["render", "scenes/s.toml", "-o", "given.gif", "--quality", "draft"]) == 0
    assert (tmp_path / "given.gif").exists()


# --------------------------------------------------------------- GIF summary
def test_gif_summary_says_what_the_file_holds(tmp_path, gl, capsys):
    from PIL import Image

    out = tmp_path / "r.gif"
    assert main(["render", "-o", str(out), "--size", "640x360", "--duration", "0.2",
                 "--fps", "60", "--quality", "draft"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    with Image.open(out) as im:
        n, size = im.n_frames, im.size
        ms = []
        for i in range(n):
            im.seek(i)
            ms.append(im.info["duration"])
    assert (n, size) == (5, (480, 270)) and set(ms) == {40}
    assert line.startswith(f"wrote {out} (5 frames, 480x270, 25 fps)")


def test_render_help_says_what_names_a_folder():
    from typer.testing import CliRunner

    from leafwind.cli import app

    text = " ".join(CliRunner().invoke(app, ["render", "--help"]).output.split())
    assert "ending in /" in text and "[output] path" in text
