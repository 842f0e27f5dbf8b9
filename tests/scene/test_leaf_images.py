"""Scene keys leaf.photo and leaf.texture: outline and texture from images drawn here."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from leafwind.errors import ConfigError
from leafwind.geometry import TextureFrame, lamina_mesh
from leafwind.scene import Scene
from leafwind.scene.config import parse_scene_config


def _scene(tmp_path: Path, **leaf) -> Scene:
    return Scene(parse_scene_config({"leaf": leaf}), base_dir=tmp_path)


def _photo(path: Path) -> tuple[float, float]:
    """An ovate leaf (tip up, broad end and so the base at the bottom) on white."""
    h, w = 240, 160
    rr, cc = np.mgrid[0:h, 0:w]
    y = (rr - 120) / 100.0
    half = 50.0 * np.sqrt(np.clip(1.0 - y * y, 0.0, None)) * (1.0 + 0.35 * y)
    inside = np.abs(cc - 80) <= half
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    img[inside] = (200, 30, 20)
    # The right half of the lamina (image right = local −X) is blue: checks the alignment.
    img[inside & (cc > 80)] = (20, 40, 210)
    Image.fromarray(img).save(path)
    return 200.0, 100.0


def test_photo_gives_outline_and_aligned_texture(tmp_path):
    pytest.importorskip("skimage")
    length_px, width_px = _photo(tmp_path / "leaf.png")
    sc = _scene(tmp_path, photo="leaf.png")
    spec = sc.leaf_spec
    out = spec.outline
    span = out.max(0) - out.min(0)
    assert span[1] == pytest.approx(0.095, rel=0.03)  # default lamina length, 9.5 cm
    assert span[0] / span[1] == pytest.approx(width_px / length_px, rel=0.15)
    frame = sc.texture_frame
    assert frame == TextureFrame.around(out)
    tex = sc.leaf_texture(resolution=128)
    assert tex.dtype == np.uint8 and tex.shape[2] == 4 and max(tex.shape[:2]) == 128
    assert sc.leaf_texture("lower") is None
    # Alpha is the outline's coverage: opaque at the centre, clear in the corners.
    h, w = tex.shape[:2]
    assert tex[h // 2, w // 2, 3] == 255 and tex[0, 0, 3] < 128 and tex[-1, -1, 3] < 128
    # Image left half is red, right half blue, as in the photo (same orientation).
    inner = tex[h // 4: 3 * h // 4]
    left, right = inner[:, : w // 3, :3].mean((0, 1)), inner[:, 2 * w // 3:, :3].mean((0, 1))
    assert left[0] > 150 and left[2] < 80
    assert right[2] > 150 and right[0] < 80
    # Tip up: the broad end (the base) is in the bottom rows.
    cover = tex[..., 3] > 128
    assert cover[3 * h // 4].sum() > cover[h // 4].sum()
    # The frame is the one the lamina mesh's uvs use by default.
    assert np.array_equal(lamina_mesh(out).uvs, lamina_mesh(out, frame=frame).uvs)


def test_texture_file_is_read_as_it_is(tmp_path):
    img = np.zeros((40, 24, 4), dtype=np.uint8)
    img[..., 1] = np.arange(24, dtype=np.uint8)[None, :] * 10
    img[..., 3] = 255
    Image.fromarray(img, "RGBA").save(tmp_path / "tex.png")
    sc = _scene(tmp_path, texture="tex.png")
    assert np.array_equal(sc.leaf_texture(), img)
    assert sc.leaf_texture("lower") is None
    # A grey JPEG-like RGB file becomes opaque RGBA.
    Image.fromarray(np.full((8, 8, 3), 90, dtype=np.uint8)).save(tmp_path / "grey.png")
    t = _scene(tmp_path, texture="grey.png").leaf_texture()
    assert t.shape == (8, 8, 4) and np.all(t[..., 3] == 255) and np.all(t[..., :3] == 90)


def test_procedural_texture_by_default(tmp_path):
    sc = _scene(tmp_path)
    up, low = sc.leaf_texture(resolution=64), sc.leaf_texture("lower", resolution=64)
    assert up.shape == low.shape and up.dtype == np.uint8 and max(up.shape[:2]) == 64
    assert not np.array_equal(up, low)
    assert np.array_equal(up, sc.leaf_texture(resolution=64))  # same seed, same bytes


@pytest.mark.parametrize("key", ["texture", "photo"])
def test_unreadable_images_name_the_key(tmp_path, key):
    with pytest.raises(ConfigError, match=rf"^leaf\.{key}: cannot read .*missing\.png"):
        sc = _scene(tmp_path, **{key: "missing.png"})
        sc.leaf_texture() if key == "texture" else sc.leaf_spec
    (tmp_path / "bad.png").write_bytes(b"not an image")
    with pytest.raises(ConfigError, match=rf"^leaf\.{key}: cannot read .*bad\.png"):
        sc = _scene(tmp_path, **{key: "bad.png"})
        sc.leaf_texture() if key == "texture" else sc.leaf_spec


def test_outline_and_photo_together_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match=r"^leaf\.photo: give leaf\.outline or leaf\.photo"):
        _ = _scene(tmp_path, photo="a.png", outline="b.svg").leaf_spec


def test_parameters_hold_every_bank_channel_per_axis():
    from leafwind.motion import AXES
    from leafwind.scene.poses_file import poses_arrays

    cfg = parse_scene_config({"layout": {"kind": "canopy", "count": 40},
                              "motion": {"y": {"beta": 2.6}}})
    sc = Scene(cfg)
    arr = poses_arrays(sc, sc.times()[:3])
    drives = sc.rig.leaves.drives
    k = arr["bank_size"]
    assert k.tolist() == [len(d.bank) for d in drives] and k.min() > 1
    for a, (ax, d) in enumerate(zip(AXES, drives, strict=True)):
        assert arr["bank_beta"][a, : k[a]].tolist() == [ch.beta for ch in d.bank]
        assert arr["bank_period"][a, : k[a]].tolist() == [ch.period for ch in d.bank]
        assert arr["bank_phase"][a, : k[a]].tolist() == [ch.phase for ch in d.bank]
        assert arr["bank_seed"][a, : k[a]].tolist() == [ch.seed for ch in d.bank]
        assert len(set(arr["bank_seed"][a, : k[a]].tolist())) == k[a]  # distinct realisations
        assert np.array_equal(arr["bank_index"][:, a], d.index)
        assert np.array_equal(arr["bank_offset"][:, a], d.offset)
        # The old per-axis scalars are the first channel's.
        assert arr[f"beta_{ax}"] == arr["bank_beta"][a, 0]
        assert arr[f"period_{ax}"] == arr["bank_period"][a, 0]
        assert arr[f"phase_{ax}"] == arr["bank_phase"][a, 0]
    assert np.all(arr["bank_beta"][1, : k[1]] != arr["bank_beta"][0, 0])  # the y override
    # Reading each leaf's channel at its offset gives the noise in the file (no gust/sync).
    calm = Scene(parse_scene_config({"layout": {"kind": "canopy", "count": 12},
                                     "wind": {"gustiness": 0.0}}))
    a2 = poses_arrays(calm, calm.times()[:4])
    from leafwind.noise import NoiseChannel

    ax = 0
    for i in (0, 5, 11):
        j = a2["bank_index"][i, ax]
        ch = NoiseChannel(beta=a2["bank_beta"][ax, j], period=a2["bank_period"][ax, j],
                          phase=a2["bank_phase"][ax, j], seed=int(a2["bank_seed"][ax, j]),
                          rate=a2["bank_rate"][ax, j])
        got = ch(a2["times"] + a2["bank_offset"][i, ax])
        assert np.allclose(got, a2["noise"][i, ax], atol=1e-12)
