"""``leafwind wind``: the scene's gust field at points, as an .npz (and a plot)."""

import numpy as np
import pytest
from PIL import Image

from leafwind.cli import main
from leafwind.scene import load_scene


def test_wind_writes_the_scenes_field_and_a_plot(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text("seed = 5\n[layout]\nkind = 'canopy'\ncount = 40\n"
                     "[wind]\ngust_length = 1.5\n")
    out, png = tmp_path / "w.npz", tmp_path / "w.png"
    rc = main(["wind", str(scene), "--at", "0,0", "--at", "1.5,-2", "--at", "-3,4",
               "--duration", "4", "--fps", "10", "-o", str(out), "--plot", str(png)])
    assert rc == 0, capsys.readouterr().err
    z = np.load(out)
    assert sorted(z.files) == ["gust", "points", "times"]
    assert z["times"].shape == (40,) and z["points"].shape == (3, 2)
    assert z["gust"].shape == (3, 40, 3)
    np.testing.assert_array_equal(z["points"], [[0, 0], [1.5, -2], [-3, 4]])
    # The numbers are the scene's own field (seed, lattice, loop): Scene.wind_field.
    sc = load_scene(scene).with_(duration=4.0, fps=10.0)
    np.testing.assert_array_equal(z["gust"], sc.wind_field(z["points"], z["times"]))
    assert np.abs(z["gust"]).max() <= sc.wind.gustiness
    assert np.ptp(z["gust"][:, :, 0], axis=0).max() > 1e-3  # the points differ
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[0] > 300 and img.shape[1] > 600
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200  # a map, not a blank page


def test_wind_without_points_samples_around_the_leaves(tmp_path):
    out = tmp_path / "w.npz"
    assert main(["wind", "--duration", "1", "--fps", "5", "-o", str(out)]) == 0
    z = np.load(out)
    assert z["points"].shape == (3, 2) and z["gust"].shape == (3, 5, 3)


@pytest.mark.parametrize("args,flag", [
    (["--at", "1"], "--at"), (["--at", "a,b"], "--at"), (["--at", "1,2,3"], "--at"),
    (["--at", "nan,0"], "--at"), (["--duration", "-1"], "--duration"),
    (["--fps", "0"], "--fps"), (["-o", "w.txt"], "--output"),
    (["--plot", "w.jpg"], "--plot"),
])
def test_wind_bad_input_one_line_nothing_written(tmp_path, capsys, monkeypatch, args, flag):
    monkeypatch.chdir(tmp_path)
    rc = main(["wind", "--duration", "1", *args])
    err = capsys.readouterr().err
    assert rc == 1
    assert flag in err and len(err.strip().splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def test_wind_bad_scene_key(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text("[wind]\ngust_length = 0.0\n")
    assert main(["wind", str(scene), "-o", str(tmp_path / "w.npz")]) == 1
    err = capsys.readouterr().err
    assert "wind.gust_length" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "w.npz").exists()
