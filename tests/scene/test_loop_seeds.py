"""Scene options: ``loop = true`` (a looping clip) and channel seeds with many leaves."""

from pathlib import Path

import numpy as np
import pytest

from leafwind.cli import main
from leafwind.errors import ConfigError
from leafwind.scene import Scene, SceneConfig, default_scene_text, load_scene_config
from leafwind.scene.config import parse_scene_config
from leafwind.scene.toml_writer import scene_toml

LAYOUTS = {"single": {}, "twig": {"kind": "twig", "pairs": 2},
           "canopy": {"kind": "canopy", "count": 80}}


def _scene(layout, **top):
    return Scene(parse_scene_config({"layout": layout, "wind": {"sync": 0.25}, **top}))


@pytest.mark.parametrize("name", list(LAYOUTS))
@pytest.mark.parametrize("duration", [10.0, 4.7])
def test_loop_poses_repeat_after_the_duration(name, duration):
    sc = _scene(LAYOUTS[name], loop=True, duration=duration)
    t = sc.times()
    a, b = sc.poses(t), sc.poses(t + duration)
    for k in ("world", "branch", "base", "local", "noise", "angles", "displacement"):
        assert np.abs(getattr(a, k) - getattr(b, k)).max() <= 1e-12, k
    assert np.ptp(a.world[..., :3, 3], axis=1).max() > 1e-3  # it does move


def test_loop_is_off_by_default_and_keeps_the_motion():
    assert SceneConfig().loop is False and load_scene_config().loop is False
    off, on = Scene(SceneConfig()), Scene(SceneConfig()).with_(loop=True)
    t = off.times()
    # Default periods 6, 8, 5 s: a 10 s clip does not loop without the option.
    assert np.abs(off.poses(t).world - off.poses(t + 10.0).world).max() > 1e-3
    assert [d.bank[0].period for d in off.rig.leaves.drives] == [6.0, 8.0, 5.0]
    assert [d.bank[0].period for d in on.rig.leaves.drives] == [5.0, 10.0, 5.0]
    assert on.parameters()["period_x"] == 5.0  # the poses file records what was used


def test_looping_scene_exports_a_closed_glTF_clip():
    from leafwind.export.gltf import bake, key_times, loop_periods

    for sc in (_scene(LAYOUTS["twig"], loop=True), _scene(LAYOUTS["canopy"], loop=True)):
        times, _ = key_times(sc.config.duration, sc.config.fps)
        assert times[-1] == sc.config.duration
        assert all(abs(10.0 / p - round(10.0 / p)) < 1e-12 for p in loop_periods(sc.rig))
        clip = bake(sc, times)
        assert clip.loop
        # The motion itself closes: the exporter's last = first key hides no jump.
        p0, p1 = sc.poses(times[[0, -1]]).world.transpose(1, 0, 2, 3)
        assert np.abs(p0 - p1).max() <= 1e-12
        for k in ("branch_t", "branch_r", "lamina_t", "lamina_r", "petiole_r", "petiole_s"):
            arr = getattr(clip, k)
            assert np.array_equal(arr[:, 0], arr[:, -1]), k
    assert not bake(_scene(LAYOUTS["twig"]), times).loop


def test_loop_round_trips_through_the_toml_writer():
    cfg = parse_scene_config({"loop": True, "duration": 6.5})
    assert load_scene_config(text=scene_toml(cfg)) == cfg


def test_default_scene_file_documents_loop():
    text = default_scene_text()
    assert "\nloop = false" in text and "duration / m" in text


@pytest.mark.parametrize("text, match", [
    ("loop = 'yes'", r"^loop must be a valid boolean, got 'yes'"),
    ("loop = 1", r"^loop must be a valid boolean, got 1"),
    ("lop = true", r"^lop: unknown key; did you mean 'loop'\?"),
    ("[wind]\nloop = true", r"^wind\.loop: unknown key"),
])
def test_bad_loop_names_the_key(text, match):
    with pytest.raises(ConfigError, match=match):
        load_scene_config(text=text)


def test_cli_scene_check_accepts_loop(tmp_path: Path, capsys):
    good = tmp_path / "loop.toml"
    good.write_text("loop = true\nduration = 8.0\n[layout]\nkind = 'twig'\n")
    assert main(["scene", "check", str(good)]) == 0
    assert "ok" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("loop = 'sometimes'\n")
    assert main(["scene", "check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "loop must be a valid boolean" in err


@pytest.mark.parametrize("layout", ["twig", "canopy"])
def test_motion_x_seed_changes_only_the_x_noise(layout):
    base = _scene(LAYOUTS[layout])
    moved = Scene(parse_scene_config({"layout": LAYOUTS[layout], "wind": {"sync": 0.25},
                                      "motion": {"x": {"seed": 1234}}}))
    t = base.times()[::3]
    a, b = base.poses(t), moved.poses(t)
    assert np.mean(np.abs(a.noise[:, 0] - b.noise[:, 0]).max(axis=1) > 0.05) > 0.9
    assert np.array_equal(a.noise[:, 1:], b.noise[:, 1:])
    assert np.array_equal(a.branch, b.branch) and np.array_equal(a.base, b.base)
    assert np.array_equal(a.angles[..., 1], b.angles[..., 1])  # θY = WY·NY untouched
    pa, pb = base.parameters(), moved.parameters()
    assert not np.array_equal(pa["bank_seed"][0], pb["bank_seed"][0])
    assert np.array_equal(pa["bank_seed"][1:], pb["bank_seed"][1:])
    for k in ("WX", "WY", "WR", "DX", "DY", "a", "bank_offset", "bank_index", "leaf_scale"):
        assert np.array_equal(pa[k], pb[k]), k
