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


MINE = """
leaves = 40
shape = "spherical"
scale = 3.0
[[level]]
curve_res = 4
[[level]]
branches = 6
length = 0.5
curve_res = 3
"""


def _write(tmp_path, preset_text: str) -> Path:
    (tmp_path / "mine.toml").write_text(preset_text)
    scene = tmp_path / "scene.toml"
    scene.write_text('[layout]\nkind = "tree"\npreset = "mine.toml"\n')
    return scene


def test_a_preset_file_of_your_own(tmp_path):
    sc = load_scene(_write(tmp_path, MINE))
    sc.check()
    assert sc.n_leaves == leaf_count(sc.config, sc) == 40
    from leafwind.motion import tree

    ref = tree(preset=tmp_path / "mine.toml", rng=0)
    assert np.array_equal(sc.layout.branch_rest, ref.branch_rest)
    # Same as a built-in written out: the cut branch's file gives the cut branch.
    from importlib import resources

    text = resources.files("leafwind").joinpath("data/trees/branch.toml").read_text()
    (tmp_path / "copy.toml").write_text(text)
    assert np.array_equal(tree(preset=tmp_path / "copy.toml").leaf_rest,
                          tree(preset="branch").leaf_rest)


@pytest.mark.parametrize("text, key", [
    (MINE.replace("curve_res = 3", "curve_res = 0"), "layout.preset.level[1].curve_res"),
    (MINE.replace("scale = 3.0", "scale = -1.0"), "layout.preset.scale"),
    (MINE.replace('"spherical"', '"oval"'), "layout.preset.shape"),
    (MINE.replace("leaves = 40", "leaves = 4.5"), "layout.preset.leaves"),
    (MINE + "colour = 1\n", "layout.preset.level[1].colour"),
    ("leaves = 3\n", "layout.preset.level"),
    ("leaves = [", "layout.preset"),
    (MINE.replace("branches = 6", "branches = 1000") + "[[level]]\nbranches = 1000\n"
     "[[level]]\nbranches = 1000\n", "layout.preset"),
])
def test_bad_preset_files_name_the_key(tmp_path, text, key):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_scene(path).check()
    assert e.value.param == key, str(e.value)
    assert str(path) in str(e.value)


def test_a_missing_preset_file_is_named(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text('[layout]\nkind = "tree"\npreset = "nowhere.toml"\n')
    with pytest.raises(ConfigError) as e:
        load_scene(scene).check()
    assert e.value.param == "layout.preset" and "no such file" in str(e.value)
