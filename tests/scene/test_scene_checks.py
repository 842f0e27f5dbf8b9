"""Scene files: what `scene check` / `poses` reject, strict values, one error form, limits,
and the camera default of each layout."""

from pathlib import Path

import numpy as np
import pytest

from leafwind.cli import main
from leafwind.errors import ConfigError, LeafwindError
from leafwind.scene import Scene, SceneConfig, default_scene_text, load_scene, load_scene_config
from leafwind.scene.config import SINGLE_LEAF_CAMERA
from leafwind.scene.limits import DURATION_MAX, FPS_MAX, check_duration, check_fps


def _run(args):
    return main([str(a) for a in args])


def _one_error(capsys) -> str:
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and cap.err.startswith("leafwind: error: "), cap.err
    return cap.err.removeprefix("leafwind: error: ").rstrip("\n")


# ------------------------------------------------------------------ camera per layout
def test_default_file_leaves_the_camera_to_the_layout():
    text = default_scene_text()
    assert "\n[camera]" not in text and "# [camera]" in text
    assert "framed automatically on the scene's bounds" in " ".join(
        line.lstrip("# ") for line in text.splitlines())
    # The single layout, camera unset: the leaf against the sky, counted as set for the
    # renderer.
    single = load_scene_config(text="")
    assert single.camera == SINGLE_LEAF_CAMERA
    assert single.camera.position == (0.21, 0.015, 0.19)
    assert single.camera.target == (0.13, 0.035, 0.0)
    assert "camera" in single.model_fields_set
    assert "camera" in Scene(SceneConfig()).config.model_fields_set
    # The embedded scene (a branch) is framed on its bounds.
    assert "camera" not in Scene.default().config.model_fields_set
    # The default file with kind = "canopy": no camera, so the renderer frames the tree.
    canopy_text = default_scene_text().replace('kind = "tree"', 'kind = "canopy"')
    canopy = load_scene_config(text=canopy_text)
    assert canopy.layout.kind == "canopy" and "camera" not in canopy.model_fields_set
    # An explicit camera stays set for every layout.
    own = load_scene_config(text="[layout]\nkind='canopy'\n[camera]\nposition=[3, 2, 5]\n")
    assert "camera" in own.model_fields_set and own.camera.position == (3.0, 2.0, 5.0)


def test_with_keeps_an_unset_camera_unset(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[layout]\nkind = 'canopy'\ncount = 20\n")
    s = load_scene(f).with_(seed=3, duration=1.0)
    assert "camera" not in s.config.model_fields_set
    # From the single leaf to a canopy: its default camera does not follow.
    c = Scene(SceneConfig()).with_(layout={"kind": "canopy", "count": 20})
    assert "camera" not in c.config.model_fields_set
    assert "camera" in Scene(SceneConfig()).with_(seed=1).config.model_fields_set


def test_renderer_camera_per_layout():
    pytest.importorskip("moderngl")
    from leafwind.render.renderer import Renderer

    # Without a GL context the renderer is not built; ask its camera rule directly.
    def camera(scene):
        r = Renderer.__new__(Renderer)
        r.size = (320, 180)
        from leafwind.render.renderer import Look, scene_bounds

        r.look = Look()
        r.scene = scene
        r.bounds = scene_bounds(scene)
        return r._scene_camera(scene)

    cam = camera(Scene(SceneConfig()))
    assert cam.eye == (0.21, 0.015, 0.19) and cam.target == (0.13, 0.035, 0.0)
    canopy = Scene(SceneConfig.model_validate({"layout": {"kind": "canopy", "count": 50}}))
    assert np.linalg.norm(np.subtract(camera(canopy).eye, camera(canopy).target)) > 3


# ------------------------------------------------------------------ check = render's checks
def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.mark.parametrize("text, files, match", [
    ('[leaf]\noutline = "nofile.csv"\n', {}, r"leaf\.outline: cannot read .*nofile\.csv"),
    ('[leaf]\noutline = "two.csv"\n', {"two.csv": "0,0\n0.01,0.05\n"},
     r"leaf\.outline: cannot read .*two\.csv.*3"),
    ('[leaf]\nphoto = "p.jpg"\n', {"p.jpg": "not an image"}, r"leaf\.photo: cannot read"),
    ('[leaf]\nphoto = "none.jpg"\n', {}, r"leaf\.photo: cannot read .*no such file"),
    ('[leaf]\ntexture = "t.png"\n', {"t.png": "not an image"}, r"leaf\.texture: cannot read"),
    ("[camera]\nposition = [0, 0, 0]\ntarget = [0, 0, 0]\n", {},
     r"camera\.target must be different from camera\.position, got \[0\.0, 0\.0, 0\.0\]"),
    ("[camera]\nfov = 175\n", {}, r"camera\.fov must be < 170"),
    ("[wind]\ndirection = [0, 1, 0]\n", {},
     r"wind\.direction must be a vector with a horizontal part"),
])
def test_check_and_poses_reject_what_render_rejects(tmp_path, capsys, text, files, match):
    for name, body in files.items():
        (tmp_path / name).write_text(body)
    f = _write(tmp_path, text)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert _run(["scene", "check", f]) == 1
    msg = _one_error(capsys)
    assert msg.startswith(f"{f}: ")
    assert __import__("re").search(match, msg), msg
    out = tmp_path / "p.npz"
    assert _run(["poses", f, "-o", out, "--duration", 0.5]) == 1
    assert _one_error(capsys) == msg  # the same line from poses
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_check_passes_a_good_outline(tmp_path, capsys):
    (tmp_path / "leaf.csv").write_text("0,0\n0.02,0.03\n0,0.08\n-0.02,0.03\n")
    f = _write(tmp_path, '[leaf]\noutline = "leaf.csv"\n')
    assert _run(["scene", "check", f]) == 0
    assert "ok" in capsys.readouterr().out


def test_errors_found_late_carry_the_file_name(tmp_path):
    f = _write(tmp_path, '[leaf]\noutline = "nofile.csv"\n')
    scene = load_scene(f)  # reading is fine; the outline is read when it is needed
    with pytest.raises(ConfigError) as e:
        _ = scene.leaf_spec
    assert str(e.value).startswith(f"{f}: leaf.outline: cannot read ")
    # ... also after with_ (what render / export do with --seed).
    with pytest.raises(ConfigError, match=f"^{__import__('re').escape(str(f))}: leaf.outline"):
        _ = scene.with_(seed=2).leaf_spec
    # A scene built in Python has no file: just key: message.
    with pytest.raises(ConfigError, match=r"^leaf\.outline: cannot read"):
        _ = Scene(scene.config).leaf_spec


def test_motion_layer_errors_become_the_scene_key_from_their_fields():
    # The motion layer's MotionError(param="speed") reads as the scene key wind.speed,
    # its fields kept (nothing parses the message).
    from leafwind.motion import Wind

    s = Scene(SceneConfig(), source="s.toml")
    with pytest.raises(ConfigError, match=r"^s\.toml: wind\.speed must be in \[0, 100\], "
                                          r"got 500\.0$") as info, s.keys("wind"):
        Wind(speed=500.0)
    assert (info.value.param, info.value.value, info.value.source) == \
        ("wind.speed", 500.0, "s.toml")
    with pytest.raises(ConfigError, match=r"^s\.toml: seed must be ≥ 0") as info, \
            s.keys("wind", {"seed": "seed"}):
        Wind(seed=-1)
    with pytest.raises(ConfigError, match=r"^s\.toml: motion: a message$"), s.keys("motion"):
        raise LeafwindError("a message")


# ------------------------------------------------------------------ strict values
@pytest.mark.parametrize("text, match", [
    ('duration = "10"', r"^duration must be a valid number, got '10'$"),
    ('fps = "30"', r"^fps must be a valid number"),
    ('[layout]\ncount = "5"', r"^layout\.count must be a valid integer"),
    ("[layout]\ncount = 2.5", r"^layout\.count must be a valid integer, got 2\.5"),
    ("seed = 1.0", r"^seed must be a valid integer, got 1\.0"),
    ('[wind]\nspeed = "4"', r"^wind\.speed must be a valid number"),
    ("[wind]\nspeed = true", r"^wind\.speed must be a valid number"),
    ("[leaf]\noutline = 5", r"^leaf\.outline must be a valid string"),
    ("loop = 1", r"^loop must be a valid boolean"),
    ("duration = nan", r"^duration must be a finite number"),
    ("[camera]\nposition = [1, 2, inf]", r"^camera\.position\.2 must be a finite number"),
])
def test_strict_values(text, match):
    with pytest.raises(ConfigError, match=match):
        load_scene_config(text=text)


def test_ints_are_accepted_for_floats():
    c = load_scene_config(text="duration = 10\nfps = 24\n[wind]\nspeed = 3\n"
                               "[camera]\nposition = [1, 2, 3]\n")
    assert c.duration == 10.0 and isinstance(c.duration, float)
    assert c.camera.position == (1.0, 2.0, 3.0)


# ------------------------------------------------------------------ clear messages
@pytest.mark.parametrize("text, match", [
    ("layout = 5", r"^layout must be a table \(\[layout\]\), got 5$"),
    ("[motion]\nx = 'a'", r"^motion\.x must be a table \(\[motion\.x\]\), got 'a'$"),
    ("[camera]\nposition = [1, 2]",
     r"^camera\.position must be a list of 3 numbers, got \[1, 2\]$"),
    ("[camera]\nup = 1", r"^camera\.up must be a list of 3 numbers, got 1$"),
    ("[camera]\nup = [0, 0, 0]",
     r"^camera\.up must be a non-zero vector, got \[0\.0, 0\.0, 0\.0\]$"),
])
def test_messages_name_the_key_not_pydantic(text, match):
    with pytest.raises(ConfigError, match=match) as e:
        load_scene_config(text=text)
    assert "Config" not in str(e.value)


def test_file_level_errors(tmp_path, capsys):
    assert _run(["scene", "check", tmp_path]) == 1
    assert _one_error(capsys) == f"{tmp_path}: is a directory, expected a scene file (.toml)"
    assert _run(["scene", "check", tmp_path / "missing.toml"]) == 1
    assert _one_error(capsys) == f"{tmp_path / 'missing.toml'}: scene file not found"
    npy = tmp_path / "noise.npy"
    npy.write_bytes(b"\x93NUMPY\x01\x00v\x00{'descr': '<f8'}")
    assert _run(["scene", "check", npy]) == 1
    msg = _one_error(capsys)
    assert msg.startswith(f"{npy}: not a scene file: not UTF-8 text") and "codec" not in msg
    bad = _write(tmp_path, 'duration = "10"\n', "bad.toml")
    assert _run(["scene", "check", bad]) == 1
    assert _one_error(capsys) == f"{bad}: duration must be a valid number, got '10'"


# ------------------------------------------------------------------ one set of limits
def test_limits_are_shared_by_the_file_and_the_options(tmp_path, capsys):
    assert (DURATION_MAX, FPS_MAX) == (3600.0, 240.0)
    assert load_scene_config(text=f"duration = {DURATION_MAX}\nfps = {FPS_MAX}\n")
    for text in (f"duration = {DURATION_MAX + 1}", "duration = 0", f"fps = {FPS_MAX + 1}",
                 "fps = 0", "fps = 5e-324", "fps = 0.000999"):
        with pytest.raises(ConfigError):
            load_scene_config(text=text)
    assert check_duration(5, "--duration") == 5.0 and check_fps(24) == 24.0
    out = tmp_path / "p.npz"
    for args, match in ((["--duration", DURATION_MAX + 1], r"^--duration must be in \(0, 3600\]"),
                        (["--duration", 0], r"^--duration must be in \(0, 3600\]"),
                        (["--fps", 241], r"^--fps must be in \[0\.001, 240\]"),
                        (["--fps", -1], r"^--fps must be in \[0\.001, 240\]"),
                        (["--fps", 5e-324], r"^--fps must be in \[0\.001, 240\]")):
        assert _run(["poses", "-o", out, *args]) == 1
        assert __import__("re").search(match, _one_error(capsys))
        assert not out.exists()


# ------------------------------------------------------------------ poses docs
def test_poses_help_documents_the_arrays(capsys):
    assert _run(["poses", "--help"]) == 0
    text = capsys.readouterr().out
    for name in ("times", "world", "local", "noise", "angles", "displacement", "WX",
                 "attachment", "branch_parent", "leaf_scale", "bank_", "docs/poses.md"):
        assert name in text, name


def test_poses_doc_lists_every_array():
    root = Path(__file__).resolve().parents[2]
    doc = (root / "docs" / "poses.md").read_text()
    from leafwind.scene import poses_arrays

    arrays = poses_arrays(Scene.default().with_(duration=0.2))
    for name in arrays:
        assert f"`{name}`" in doc or f"`{name[:-2]}_x`" in doc, name
    conv = (root / "docs" / "conventions.md").read_text()
    assert "positive θX\nmoves the tip towards −Y, down" in conv
    assert "poses.md" in conv and "docs/poses.md" in (root / "README.md").read_text()
