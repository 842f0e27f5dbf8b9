"""The viewer's settings on a tree scene: every layout in the list, the leaf count kept."""

from __future__ import annotations

from leafwind.motion import LAYOUTS
from leafwind.scene import Scene
from leafwind.scene.config import parse_scene_config
from leafwind.viewer.state import effective, with_value


def test_a_tree_keeps_its_presets_leaves_when_a_setting_changes():
    cfg = parse_scene_config({"layout": {"kind": "tree", "preset": "branch"}})
    assert effective(cfg, "layout.count") == 48
    cfg2 = with_value(cfg, "wind.speed", 9.0)
    assert cfg2.layout.count is None and Scene(cfg2).n_leaves == 48
    cfg3 = with_value(cfg2, "layout.count", 20)
    assert Scene(cfg3).n_leaves == 20
    grove = parse_scene_config({"layout": {"kind": "grove", "trees": 2, "preset": "branch"}})
    assert effective(grove, "layout.count") == 48


def test_the_viewer_lists_every_layout():
    from leafwind.viewer import app

    assert app._LAYOUTS == LAYOUTS and {"tree", "grove"} <= set(LAYOUTS)
