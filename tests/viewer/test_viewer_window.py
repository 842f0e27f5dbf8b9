"""The real window under Xvfb: screenshots at two times, a slider and a key driven by
xdotool, the saved TOML, and its first frame rendered headless against the viewer's.

Xvfb and xdotool come from Debian's packages (``make test`` installs them); where they
cannot be installed these tests skip and say so.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("moderngl_window", reason="the viewer extra is not installed: "
                    "pip install 'leafwind[viewer]'")

SIZE = (480, 400)
VIEW = [sys.executable, "-m", "leafwind", "view", "--quality", "draft",
        "--size", f"{SIZE[0]}x{SIZE[1]}"]


@pytest.fixture(scope="module")
def display():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed and could not be (apt-get install xvfb)")
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "800x600x24",
                             "-nolisten", "tcp"], pass_fds=(w,), stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as fh:
        number = fh.readline().strip()  # Xvfb picks a free display number and says which
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def _env(display: str) -> dict[str, str]:
    env = dict(os.environ)
    env["DISPLAY"] = display
    return env


def _green(img: np.ndarray) -> np.ndarray:
    x = img.astype(int)
    return (x[..., 1] > x[..., 0] + 12) & (x[..., 1] > x[..., 2] + 25)


def _png(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


def test_screenshots_move_and_saved_toml_renders_the_same_first_frame(display, tmp_path):
    a, b, saved = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "s.toml"
    out = subprocess.run(
        [*VIEW, "--save-to", str(saved), "--at", f"0:screenshot={a}", "--at", "0:save",
         "--at", f"1.0:screenshot={b}", "--at", "1.0:quit"],
        env=_env(display), capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    times = [float(t) for t in re.findall(r"^screenshot \S+ t=(\S+)$", out.stdout, re.M)]
    assert len(times) == 2 and times[0] == 0.0 and times[1] >= 1.0
    ia, ib = _png(a), _png(b)
    assert ia.shape == (SIZE[1], SIZE[0], 3)
    ga, gb = _green(ia), _green(ib)
    assert ga.sum() > 2000 and gb.sum() > 2000          # the leaf is drawn
    assert (ga ^ gb).sum() > 100                        # and it has moved
    # The saved settings, rendered headless at the viewer's size and quality.
    from leafwind.render import Renderer
    from leafwind.render.job import QUALITY
    from leafwind.scene import load_scene

    samples, shadow, detail = QUALITY["draft"]
    r = Renderer(load_scene(saved), size=SIZE, samples=samples, shadow_size=shadow,
                 detail=detail)
    try:
        ref = r.render(times[0]).astype(int)
    finally:
        r.release()
    diff = np.abs(ref - ia)
    assert diff.mean() < 1.0 and np.quantile(diff.max(-1), 0.99) < 12
    assert (_green(ref) ^ ga).sum() < 0.02 * ga.sum()


def _xdo(display: str, *args: str) -> str:
    return subprocess.run(["xdotool", *args], env=_env(display), capture_output=True,
                          text=True, timeout=20, check=True).stdout


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 40.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"viewer exited: {proc.communicate()}")
        if time.monotonic() > end:
            proc.kill()
            raise AssertionError(f"{path} not written in {timeout} s")
        time.sleep(0.1)


def _save_until(display: str, saved: Path, proc: subprocess.Popen, done, timeout=40.0,
                again=None):
    """Press Ctrl+S until the saved TOML satisfies ``done``; return it parsed. Each save
    replaces the file (a new inode), so every press is seen to have landed. ``again``:
    an input to repeat before each save (idempotent, such as a click on one spot of a
    slider), for inputs a busy viewer can miss."""
    import tomllib

    end = time.monotonic() + timeout
    while True:
        if again is not None:
            again()
        before = _stamp(saved)
        _xdo(display, "key", "ctrl+s")
        while _stamp(saved) == before:
            if proc.poll() is not None:
                raise AssertionError(f"viewer exited: {proc.communicate()}")
            if time.monotonic() > end:
                proc.kill()
                raise AssertionError(f"{saved} not saved in {timeout} s")
            time.sleep(0.05)
        data = tomllib.loads(saved.read_text())
        if done(data):
            return data
        if time.monotonic() > end:
            raise AssertionError(f"the saved settings never showed the change: {data}")


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_mtime_ns


def test_slider_and_key_by_synthetic_input_reach_the_saved_toml(display, tmp_path):
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed and could not be (apt-get install xdotool)")
    layout, saved = tmp_path / "layout.json", tmp_path / "s.toml"
    proc = subprocess.Popen([*VIEW, "--save-to", str(saved), "--layout-json", str(layout),
                             "--no-help-overlay"], env=_env(display),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(layout, proc)
        rects = json.loads(layout.read_text())["widgets"]
        wid = _xdo(display, "search", "--sync", "--pid", str(proc.pid)).split()[0]
        x, y, w, h = rects["wind.gustiness"]
        assert 0 < y < SIZE[1] - h                      # on screen, so a person could use it
        _xdo(display, "windowfocus", "--sync", wid)

        def click() -> None:
            # The same click on the same spot, repeated until a save shows it: this test
            # failed once under heavy load with the slider unchanged (a lost click; the
            # cause was not found), and a repeated click sets the same value.
            _xdo(display, "mousemove", "--window", wid, str(int(x + 0.75 * w)),
                 str(int(y + h / 2)))
            _xdo(display, "click", "1")
            _xdo(display, "mousemove", "--window", wid, str(SIZE[0] - 20), str(SIZE[1] - 20))

        # Each step is seen in a save (Ctrl+S, repeated until it shows), not after a sleep.
        _save_until(display, saved, proc,
                    lambda d: d["wind"]["gustiness"] == pytest.approx(0.75, abs=0.06),
                    again=click)
        _xdo(display, "key", "Up", "Up")
        data = _save_until(display, saved, proc, lambda d: d["wind"]["speed"] == 8.0)
        _xdo(display, "key", "Escape")
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert data["wind"]["gustiness"] == pytest.approx(0.75, abs=0.06)   # the slider
    assert data["wind"]["speed"] == pytest.approx(8.0)                 # Up, Up: 7.0 + 2 x 0.5
    assert f"saved {saved}" in out


def test_no_display_is_one_line_and_exit_1():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-m", "leafwind", "view"], env=env,
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and "needs a display" in out.stderr


def test_missing_extra_names_the_install_line(display):
    code = ("import sys; sys.modules['moderngl_window'] = None\n"
            "from leafwind.cli import main; sys.exit(main(['view']))")
    out = subprocess.run([sys.executable, "-c", code], env=_env(display),
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and "pip install 'leafwind[viewer]'" in out.stderr


@pytest.mark.parametrize(("at", "words"), [
    (["1:save"], "Is a directory"),                                   # --save-to is a folder
    (["1:set=motion.wx=abc"], "motion.wx must be a valid number, got 'abc'"),
    (["1:set=nokey=1"], "nokey: unknown key; allowed keys: seed"),
    (["1:set=motion.wxx=1"], "motion.wxx: unknown key; did you mean 'motion.wx'?"),
    (["1:set=motion.x.beta=3.5"], "motion.x.beta must be < 3"),
    (["1:set=motion.wx"], "set needs key.path=value"),
    (["1:screenshot=DIR"], "Is a directory"),
    (["1:video=DIR/x.avi"], "must be a .mp4 or .gif file"),
    (["1:quit=now"], "quit takes no argument"),
])
def test_bad_save_to_and_actions_are_one_line_before_the_window(display, tmp_path, at, words):
    folder = tmp_path / "d.toml"
    folder.mkdir()
    save_to = folder if at == ["1:save"] else tmp_path / "s.toml"
    args = [a.replace("DIR", str(folder)) for a in at]
    out = subprocess.run(
        [*VIEW, "--save-to", str(save_to), *(x for a in args for x in ("--at", a)),
         "--at", "2:quit"], env=_env(display), capture_output=True, text=True, timeout=60)
    assert out.returncode == 1, out.stderr
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("leafwind: error: ")
    assert words in out.stderr
    if at[0].startswith("1:set"):
        assert f"--at: {at[0]!r}: " in out.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["d.toml"]  # nothing written
