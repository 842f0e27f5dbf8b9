import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from leafwind.cli import main
from leafwind.errors import ConfigError
from leafwind.motion import LeafMotionParams
from leafwind.scene import (
    POSES_ARRAYS,
    Scene,
    SceneConfig,
    default_scene_text,
    load_scene,
    load_scene_config,
)

#: What the embedded default scene sets beyond the model's defaults (marked "this scene").
DEFAULT_SCENE = {"layout": {"kind": "tree", "preset": "branch"},
                 "wind": {"preset": "moderate-breeze"}}


def test_default_text_is_the_model_defaults_but_three_keys():
    text = default_scene_text()
    data = tomllib.loads(text)
    assert load_scene_config() == SceneConfig.model_validate(DEFAULT_SCENE)
    assert load_scene_config() != SceneConfig()
    assert text.count("# this scene") == 3
    # Every section of the model appears in the file; [camera] commented out, because its
    # default depends on the layout.
    assert set(SceneConfig.model_fields) - {"camera"} <= set(data)
    assert "camera" not in data and "# [camera]" in default_scene_text()


def test_model_defaults_are_one_leaf_on_a_twig_with_the_species_motion():
    s = Scene(SceneConfig())
    assert s.n_leaves == 1 and len(s.rig.branches) == 1
    assert s.motion_params == LeafMotionParams()
    assert s.times().size == 300


def test_default_scene_is_the_branch_in_a_moderate_breeze():
    s = Scene.default()
    assert s.config.layout.kind == "tree" and s.config.layout.preset == "branch"
    assert 30 <= s.n_leaves <= 80                     # the close-up branch
    assert s.wind.speed == 7.0                        # Beaufort 4
    assert s.motion_params == LeafMotionParams()      # the species' motion
    assert s.config.motion.flutter > 0 and s.config.motion.bend > 0
    assert s.times().size == 300


@pytest.mark.parametrize("text, match", [
    ("[wind]\nspeed = -3", r"wind\.speed must be ≥ 0, got -3"),
    ("[wind]\nsped = 3", r"wind\.sped: unknown key; did you mean 'wind\.speed'\?"),
    ("duraton = 3", r"did you mean 'duration'"),
    ("[motion.x]\nbeta = 3.4", r"motion\.x\.beta must be < 3, got 3\.4"),
    ("[layout]\nkind = 'bush'", r"layout\.kind must be one of .*'canopy'.*, got 'bush'"),
    ("[wind]\npreset = 'hurricane'", r"wind\.preset must be one of[^;]*, got 'hurricane'$"),
    ("[wind]\npreset = 'gentel-breeze'",
     r"got 'gentel-breeze'; did you mean 'gentle-breeze'\?$"),
    ("[layout]\nkind = 'tree'\npreset = 'cornus-walter'",
     r"layout\.preset must be .*got 'cornus-walter'; did you mean 'cornus-walteri'\?$"),
    ("[motion.x]\nmethod = 'spectrl'", r"got 'spectrl'; did you mean 'spectral'\?$"),
    ("fps = 'fast'", r"fps must be a valid number.*got 'fast'"),
    ("x = [", r"invalid TOML"),
])
def test_errors_name_key_value_and_allowed(text, match):
    with pytest.raises(ConfigError, match=match):
        load_scene_config(text=text)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["speed", "gustiness", "turbulence", "sync"]),
       st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v < 0 or v > 100))
def test_bad_wind_values_are_config_errors(key, value):
    with pytest.raises(ConfigError, match=f"wind.{key}"):
        load_scene_config(text=f"[wind]\n{key} = {value!r}")


def _run(args):
    return main([str(a) for a in args])


def test_cli_poses_writes_the_contract(tmp_path: Path):
    scene = tmp_path / "s.toml"
    scene.write_text("[layout]\nkind = 'twig'\npairs = 2\n")
    out = tmp_path / "p.npz"
    png = tmp_path / "t.png"
    assert _run(["poses", scene, "--duration", 2, "--fps", 10, "--seed", 3, "-o", out,
                 "--plot", png, "--compare-helix"]) == 0
    z = np.load(out)
    L, T = 4, 20
    shapes = {"times": (T,), "world": (L, T, 4, 4), "local": (L, T, 4, 4),
              "noise": (L, 3, T), "angles": (L, T, 3), "displacement": (L, T, 2),
              "flutter": (L, T, 2), "bend": (L, T, 2)}
    for k in POSES_ARRAYS:
        assert z[k].shape == shapes[k]
    assert np.allclose(z["angles"][..., 0], z["WX"][:, None] * z["noise"][:, 0])
    amp = z["flutter_amplitude"]   # P, Q, B, C bound the flutter and the bend
    assert np.all(np.abs(z["flutter"]) <= amp[:, None, :2]) and np.abs(z["flutter"]).max() > 0
    assert np.all(np.abs(z["bend"][..., 0]) <= amp[:, None, 2])
    assert np.all((z["bend"][..., 1] >= 0) & (z["bend"][..., 1] <= amp[:, None, 3]))
    assert int(z["seed"]) == 3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Same seed, same bytes.
    out2 = tmp_path / "q.npz"
    _run(["poses", scene, "--duration", 2, "--fps", 10, "--seed", 3, "-o", out2])
    z2 = np.load(out2)
    assert all(z[k].tobytes() == z2[k].tobytes() for k in POSES_ARRAYS)


@pytest.mark.parametrize("text", ["[wind]\nspeed = -3\n", "nonsense = 1\n", "[leaf]\npetiole='x'\n",
                                  "fps = 0\n", "[[x]]\n"])
def test_cli_bad_scene_one_line_exit_1_nothing_written(tmp_path: Path, capsys, text):
    scene = tmp_path / "bad.toml"
    scene.write_text(text)
    out = tmp_path / "p.npz"
    assert _run(["poses", scene, "-o", out]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("leafwind: error:")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]
    assert _run(["scene", "check", scene]) == 1


def test_cli_scene_default_and_check(tmp_path: Path, capsys):
    assert _run(["scene", "default"]) == 0
    text = capsys.readouterr().out
    f = tmp_path / "d.toml"
    f.write_text(text)
    assert _run(["scene", "check", f]) == 0
    assert "ok" in capsys.readouterr().out
    assert load_scene(f).config == load_scene_config()
    assert _run(["scene", "check", tmp_path / "missing.toml"]) == 1
