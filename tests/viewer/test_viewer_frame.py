"""The frame loop's cheap paths give the same answers as the exact ones (the plot's sliding
window, the cached slider values), and the panel's channel seed sliders (headless imgui,
driven by mouse events) reshape that channel's noise for a multi-leaf layout."""

from __future__ import annotations

import time

import numpy as np
import pytest

from leafwind.scene import Scene
from leafwind.viewer.state import Probe


@pytest.fixture(scope="module")
def canopy():
    return Scene.default().with_(layout={"kind": "canopy", "count": 300})


@pytest.fixture(scope="module")
def ctx():
    from leafwind.render import create_context

    try:
        c = create_context()
    except Exception as exc:  # no EGL / GL here
        pytest.skip(str(exc))
    yield c
    c.release()


def _exact(probe, t):
    return np.stack([d(np.linspace(t - 5.0, t, 200))[0] for d in probe.drives])


def test_probe_window_follows_values_and_reads_in_blocks(canopy):
    probe = Probe(canopy)
    reads = []
    grid = probe._grid

    def counting(a, b):
        reads.append(b - a)
        return grid(a, b)

    probe._grid = counting
    t, steps = 0.0, 0
    for dt in [1 / 60] * 240 + [-2.0] + [1 / 60] * 30 + [40.0] + [0.0] * 3:
        t = max(0.0, t + dt)
        w = probe.window(t)
        steps += 1
        assert w.shape == (3, 200) and w.dtype == np.float32
        # Linear between samples 25 ms apart: close to the exact reads of values() (the
        # plot spans [-1, 1]; 0.05 is 1/40 of its height), its head included.
        np.testing.assert_allclose(w, _exact(probe, t), atol=0.05)
        np.testing.assert_allclose(w[:, -1], probe.values(t)[:, -1], atol=0.05)
    # 4 s of play at 60 fps: a handful of block reads, not one per frame; the jump back
    # and the jump ahead each read the window afresh.
    assert len(reads) <= 8 and steps == 275
    # On the grid, the window is the exact read.
    t = 200 * probe._h
    np.testing.assert_allclose(probe.window(t), _exact(probe, t), atol=1e-6)


AXES = {"x": 0, "y": 1, "r": 2}


def _tables(scene, k):
    """Axis ``k``'s noise: every channel of the leaves' bank for that drive."""
    return np.concatenate([np.ravel(c.table) for c in scene.rig.leaves.drives[k].bank])


def _frame(core, imgui, rects, mouse=None, down=None):
    io = imgui.get_io()
    if mouse is not None:
        io.add_mouse_pos_event(*mouse)
    if down is not None:
        io.add_mouse_button_event(0, down)
    core.tick(1 / 60)
    imgui.new_frame()
    from leafwind.viewer.app import build_panel

    build_panel(core, imgui, fps=60.0, show_help=False, rects=rects)
    imgui.render()


def _settle(core, imgui, rects):
    """Frames until the worker's newest build is the scene shown."""
    deadline = time.monotonic() + 60
    while core.worker.busy or core.scene.config != core.config:
        assert time.monotonic() < deadline, "the worker did not finish"
        time.sleep(0.01)
        _frame(core, imgui, rects)


def _click(core, imgui, rects, path, frac):
    """Press and release the left button at ``frac`` of the slider ``path``'s width."""
    x, y, w, h = rects[path]
    pos = (x + frac * w, y + h / 2)
    _frame(core, imgui, rects, mouse=pos)
    _frame(core, imgui, rects, down=True)
    _frame(core, imgui, rects, down=False)
    _frame(core, imgui, rects, mouse=(-1.0, -1.0))


def test_cached_values_follow_the_settings(ctx, canopy):
    from leafwind.viewer.app import ViewerCore

    core = ViewerCore(canopy, ctx, size=(64, 36), quality="draft")
    try:
        assert core.value("motion.wx") == pytest.approx(0.30)
        core.set("motion.wx", 0.5)
        assert core.value("motion.wx") == 0.5
        core.set("motion.x.seed", 77)
        assert core.value("motion.x.seed") == 77 and core.value("motion.wx") == 0.5
        core.worker.wait()
    finally:
        core.close()


def test_channel_seed_sliders_reshape_their_channel_for_a_canopy(ctx, canopy, tmp_path):
    imgui = pytest.importorskip("imgui_bundle").imgui
    from leafwind.scene import load_scene
    from leafwind.viewer.app import ViewerCore

    core = ViewerCore(canopy, ctx, size=(64, 36), quality="draft")
    imgui.create_context()
    try:
        io = imgui.get_io()
        io.display_size = (640, 1400)
        io.set_ini_filename("")
        io.fonts.get_tex_data_as_rgba32()
        rects: dict[str, list[float]] = {}
        for _ in range(2):
            _frame(core, imgui, rects)
        assert len(core.scene.rig.leaves) == 300
        # X's slider by the mouse (its header is open); Y's and R's (collapsed headers)
        # through the same ViewerCore.set their sliders call.
        for ax, k in AXES.items():
            path = f"motion.{ax}.seed"
            before = {j: _tables(core.scene, j) for j in AXES.values()}
            probe_before = core.probe.values(3.0)
            old = core.value(path)
            if ax == "x":
                _, y, _, h = rects[path]
                assert 0 <= y and y + h <= io.display_size.y  # on screen, so clickable
                _click(core, imgui, rects, path, 0.7)
                # An enabled slider jumps to where it is pressed (its grab's padding aside).
                assert abs(core.value(path) - 700) < 50
            else:
                core.set(path, old + 100 * (k + 1))
            new = core.value(path)
            assert new != old
            _settle(core, imgui, rects)
            assert getattr(core.scene.config.motion, ax).seed == new
            # That channel's noise, only that one, is new for every leaf ...
            for j in AXES.values():
                same = np.array_equal(_tables(core.scene, j), before[j])
                assert same == (j != k), (ax, j)
            # ... and so is leaf 0's plot of it.
            probe_after = core.probe.values(3.0)
            for j in AXES.values():
                moved = not np.allclose(probe_after[j], probe_before[j])
                assert moved == (j == k), (ax, j)
        # The saved TOML carries the three seeds, and loads to the same noise.
        out = core.save_toml(tmp_path / "seeds.toml")
        loaded = load_scene(out)
        for ax, k in AXES.items():
            assert getattr(loaded.config.motion, ax).seed == core.value(f"motion.{ax}.seed")
            np.testing.assert_array_equal(_tables(loaded, k), _tables(core.scene, k))
    finally:
        imgui.destroy_context()
        core.worker.wait()
        core.close()


def test_single_leaf_channel_seed_still_reshapes_its_channel(ctx):
    from leafwind.viewer.app import ViewerCore

    core = ViewerCore(Scene.default(), ctx, size=(64, 36), quality="draft")
    try:
        before = _tables(core.scene, 1)
        core.set("motion.y.seed", core.value("motion.y.seed") + 1)
        built = core.worker.wait()
        assert built is not None and built.scene is not None
        assert not np.array_equal(_tables(built.scene, 1), before)
        np.testing.assert_array_equal(_tables(built.scene, 0), _tables(core.scene, 0))
    finally:
        core.close()


def test_failed_writes_while_running_show_on_the_status_line_and_the_viewer_goes_on(
        ctx, tmp_path, capsys):
    from leafwind.viewer.app import ViewerCore

    save_to = tmp_path / "s.toml"
    core = ViewerCore(Scene.default(), ctx, size=(64, 36), quality="draft", save_to=save_to)
    try:
        core.tick(0.0)
        core.draw()
        save_to.mkdir()  # the folder appears after start: Ctrl+S cannot write there now
        assert core.save_toml() is None
        assert "cannot write" in core.error and str(save_to) in core.error
        (tmp_path / "shot.png").mkdir()
        assert core.screenshot(tmp_path / "shot.png") is None
        assert "shot.png" in core.error
        (tmp_path / "v.mp4").mkdir()
        core.toggle_video(tmp_path / "v.mp4")
        assert core.video is None and "v.mp4" in core.error
        err = capsys.readouterr().err
        assert err.count("\n") == 3 and "the viewer goes on" in err
        # Still running: the next frame draws, and a good path saves and clears the error.
        core.tick(1 / 30)
        core.draw()
        assert core.save_toml(tmp_path / "ok.toml") == tmp_path / "ok.toml"
        assert core.error == "" and core.status == f"saved {tmp_path / 'ok.toml'}"
        assert core.screenshot(tmp_path / "ok.png") == tmp_path / "ok.png"
    finally:
        core.close()
