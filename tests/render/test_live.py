"""The viewer's hooks on the Renderer: live scene updates, the cross-fade, resize, read."""

from __future__ import annotations

import numpy as np
import pytest

from leafwind.render import Renderer
from leafwind.scene import Scene, SceneConfig


def _scene(**motion) -> Scene:
    return Scene(SceneConfig.model_validate({"motion": motion}))


@pytest.fixture()
def renderer(gl, scene):
    r = Renderer(scene, size=(96, 64), samples=0, shadow_size=256, ctx=gl)
    yield r
    r.release()


def test_update_same_scene_is_a_no_op(renderer, scene):
    before = renderer.render(1.3).copy()
    renderer.update_scene(Scene(scene.config))
    assert np.array_equal(renderer.render(1.3), before)


def test_update_changes_the_motion_and_matches_a_fresh_renderer(gl, renderer):
    t = 2.1
    before = renderer.render(t).copy()
    changed = _scene(wx=0.9, x={"seed": 5})
    renderer.update_scene(changed)
    after = renderer.render(t).copy()
    assert np.abs(after.astype(int) - before).max() > 20
    fresh = Renderer(changed, size=(96, 64), samples=0, shadow_size=256, ctx=gl,
                     camera=renderer.camera)
    try:
        assert np.array_equal(fresh.render(t), after)
    finally:
        fresh.release()


def test_fade_starts_at_the_old_tables_and_ends_at_the_new(renderer):
    t = 2.1
    old = renderer.gpu_lamina_matrices(t)
    renderer.update_scene(_scene(x={"seed": 9}, y={"seed": 8}, r={"seed": 7}), fade=True)
    assert renderer.prev_weight == 1.0
    np.testing.assert_allclose(renderer.gpu_lamina_matrices(t), old, atol=1e-6)
    renderer.prev_weight = 0.5
    half = renderer.gpu_lamina_matrices(t)
    renderer.prev_weight = 0.0
    new = renderer.gpu_lamina_matrices(t)
    assert np.abs(new - old).max() > 1e-3
    # Halfway lies between: the fade is a blend of the channel values, no jump past either.
    gap = np.abs(new - old).max()
    assert np.abs(half - old).max() < gap and np.abs(half - new).max() < gap


def test_update_to_a_canopy_changes_instance_counts(renderer):
    renderer.update_scene(Scene(SceneConfig.model_validate(
        {"layout": {"kind": "canopy", "count": 300}})))
    assert renderer.n_leaves == 300
    img = renderer.render(0.5)
    assert img.shape == (64, 96, 3)


def test_resize_and_read(renderer):
    renderer.render(0.0)
    renderer.resize((80, 40))
    img = renderer.render(0.0)
    assert img.shape == (40, 80, 3)
    assert np.array_equal(renderer.read(), img)
