"""The frame loop's cheap paths give the same answers as the exact ones: the plot's sliding
window, the structural branches' compiled poses, the cached slider values, and the panel
(headless imgui) saying when a channel seed has no effect."""

from __future__ import annotations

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
        # Linear between samples 25 ms apart: close to the exact reads of values().
        np.testing.assert_allclose(w, _exact(probe, t), atol=0.05)
        np.testing.assert_allclose(w[:, -1], probe.values(t)[:, -1], atol=0.02)
    # 4 s of play at 60 fps: a handful of block reads, not one per frame; the jump back
    # and the jump ahead each read the window afresh.
    assert len(reads) <= 8 and steps == 275
    # On the grid, the window is the exact read.
    t = 200 * probe._h
    np.testing.assert_allclose(probe.window(t), _exact(probe, t), atol=1e-6)


def test_fast_branch_poses_match_branchset(canopy):
    from leafwind.viewer._branches import FastBranchPoses

    rig = canopy.rig
    fast = FastBranchPoses.build(rig.branches, rig.leaves.drives)
    if fast is None:
        pytest.skip("motion's compiled kernels are off (numba missing or LEAFWIND_NO_JIT)")
    times = np.array([0.0, 0.37, 5.0, 123.4])
    np.testing.assert_allclose(fast.poses(times), rig.branches.poses(times), atol=1e-12)
    one = fast.poses(np.array([2.5]))
    assert fast.poses(np.array([2.5])) is one  # asked again in the same frame: cached
    np.testing.assert_allclose(one, rig.branches.poses([2.5]), atol=1e-12)


def test_core_poses_values_and_seed_panel(ctx, canopy):
    imgui = pytest.importorskip("imgui_bundle").imgui
    from leafwind.motion import BranchSet
    from leafwind.viewer._branches import FastBranchPoses
    from leafwind.viewer.app import ViewerCore, build_panel, unused_note

    core = ViewerCore(canopy, ctx, size=(64, 36), quality="draft")
    try:
        r = core.renderer
        if isinstance(r._struct_set, FastBranchPoses):  # swapped: the same poses
            ref = r._struct_set.branches
            assert isinstance(ref, BranchSet)
            np.testing.assert_allclose(r._struct_set.poses([1.25]), ref.poses([1.25]),
                                       atol=1e-12)
        # Cached values follow every change of the settings.
        assert core.value("motion.wx") == pytest.approx(0.30)
        core.set("motion.wx", 0.5)
        assert core.value("motion.wx") == 0.5
        assert not core.channel_seeds_live  # 300 leaves: the scene seed draws the noise
        assert "scene seed" in unused_note(core, "motion.r.seed")
        assert unused_note(core, "motion.r.beta") == unused_note(core, "seed") == ""
        imgui.create_context()
        try:
            io = imgui.get_io()
            io.display_size = (640, 900)
            io.set_ini_filename("")
            io.fonts.get_tex_data_as_rgba32()
            rects: dict[str, list[float]] = {}
            for _ in range(2):
                core.tick(1 / 60)
                imgui.new_frame()
                build_panel(core, imgui, fps=60.0, show_help=True, rects=rects)
                imgui.render()
            assert "motion.x.seed" in rects  # drawn (disabled, with its tooltip)
        finally:
            imgui.destroy_context()
        core.worker.wait()
    finally:
        core.close()


def test_single_leaf_keeps_channel_seeds_live(ctx):
    from leafwind.viewer.app import ViewerCore, unused_note

    core = ViewerCore(Scene.default(), ctx, size=(64, 36), quality="draft")
    try:
        assert core.channel_seeds_live and unused_note(core, "motion.x.seed") == ""
    finally:
        core.close()
