"""Tree and grove scenes: the [layout] keys, their errors, the example files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from leafwind.errors import ConfigError
from leafwind.motion import TREE_PRESETS
from leafwind.scene import Scene, load_scene
from leafwind.scene.budget import leaf_count
from leafwind.scene.config import parse_scene_config

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _scene(**layout) -> Scene:
    return Scene(parse_scene_config({"layout": layout}))


def test_unknown_preset_names_the_key_and_the_choices():
    with pytest.raises(ConfigError) as e:
        parse_scene_config({"layout": {"kind": "tree", "preset": "oak"}})
    assert e.value.param == "layout.preset"
    assert e.value.value == "oak"
    assert all(repr(p) in str(e.value) for p in TREE_PRESETS)


@pytest.mark.parametrize("layout, key", [
    ({"kind": "grove", "trees": 2, "positions": [[0, 0]]}, "layout.positions"),
    ({"kind": "grove", "positions": [[0, 0, 1]]}, "layout.positions"),
    ({"kind": "grove", "positions": []}, "layout.positions"),
    ({"kind": "grove", "trees": 0}, "layout.trees"),
    ({"kind": "tree", "count": 0}, "layout.count"),
    ({"kind": "tree", "species": "oak"}, "layout.species"),
])
def test_bad_tree_keys_are_named(layout, key):
    with pytest.raises(ConfigError) as e:
        parse_scene_config({"layout": layout})
    assert e.value.param == key


def test_count_is_the_presets_unless_given_and_the_budget_knows_it():
    sc = _scene(kind="tree", preset="branch")
    assert sc.n_leaves == leaf_count(sc.config) == 48
    sc = _scene(kind="tree", preset="branch", count=30)
    assert sc.n_leaves == leaf_count(sc.config) == 30
    g = _scene(kind="grove", preset="branch", positions=[[0, 0], [3, 0]], count=10)
    assert g.n_leaves == leaf_count(g.config) == 20
    assert leaf_count(parse_scene_config({"layout": {"kind": "grove"}})) == 5 * 3000


def test_canopy_keys_still_work():
    sc = _scene(kind="canopy", count=40, pairs=2, height=2.0, branches=3)
    assert sc.n_leaves == 40 and sc.layout.ground is None
    assert sc.layout.branch_length[0] == 2.0


def test_grove_seeds_come_from_the_scene_seed():
    a = Scene(parse_scene_config({"seed": 1, "layout": {"kind": "grove", "trees": 2,
                                                        "preset": "branch"}}))
    b = Scene(parse_scene_config({"seed": 2, "layout": {"kind": "grove", "trees": 2,
                                                        "preset": "branch"}}))
    assert not np.array_equal(a.layout.branch_rest[:4], b.layout.branch_rest[:4])


@pytest.mark.parametrize("name", ["branch", "tree", "grove-breeze", "grove-gale"])
def test_tree_examples_are_valid_scenes(name):
    sc = load_scene(EXAMPLES / f"{name}.toml")
    sc.check()
    kind = "tree" if name in ("branch", "tree") else "grove"
    assert sc.config.layout.kind == kind
    assert sc.layout.ground == 0.0
