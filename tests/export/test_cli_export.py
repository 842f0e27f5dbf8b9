"""`leafwind export`: real runs on small scenes; bad input: one line, exit 1, nothing written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from leafwind.cli import main
from leafwind.export.gltf import gltf_bytes
from leafwind.scene import load_scene


def test_export_default_scene_glb(tmp_path: Path, validate, read_gltf, capsys) -> None:
    out = tmp_path / "sub" / "scene.glb"
    assert main(["export", "-o", str(out), "--duration", "1", "--fps", "12", "--seed", "4",
                 "--texture-size", "64"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert validate(out)[0]["errors"] == 0
    f = read_gltf(out)
    assert f.doc.extras["leafwind"] == {"duration": 1.0, "fps": 12.0, "seed": 4, "keys": 13,
                                        "loop": False}
    # The CLI is the API: same scene, same options, same bytes.
    api = gltf_bytes(load_scene().with_(seed=4), stem="scene", duration=1.0, fps=12.0,
                     texture_resolution=64)
    assert out.read_bytes() == api["scene.glb"]
    assert [p.name for p in out.parent.iterdir()] == ["scene.glb"]   # no temporary left


def test_export_scene_file_gltf_with_tolerance(tmp_path: Path, validate) -> None:
    toml = tmp_path / "twig.toml"
    toml.write_text('duration = 1.0\nfps = 10.0\n[layout]\nkind = "twig"\npairs = 2\n')
    out = tmp_path / "twig.gltf"
    assert main(["export", str(toml), "-o", str(out), "--tolerance", "1e-4",
                 "--texture-size", "32"]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert [re.sub(r"\.[0-9a-f]{12}\.", ".HASH.", n) for n in names] == [
        "twig.HASH.bin", "twig.gltf", "twig.toml", "twig_leaf.HASH.png"]
    assert validate(out)[0] == {**validate(out)[0], "errors": 0, "warnings": 0}


@pytest.mark.parametrize("args, words", [
    (["-o", "{d}/x.obj"], "--output must be a .glb, .gltf, .usda, .usdc, .usd or .usdz file"),
    (["-o", "{d}/x.glb", "--fps", "0"], "fps"),
    (["-o", "{d}/x.glb", "--duration", "-2"], "duration"),
    (["-o", "{d}/x.glb", "--tolerance", "-1"], "tolerance"),
    (["-o", "{d}/x.glb", "--loop"], "whole multiple"),
    (["-o", "{d}/x.glb", "--seed", "-3"], "seed"),
    (["{d}/missing.toml", "-o", "{d}/x.glb"], "not found"),
    (["{d}/bad.toml", "-o", "{d}/x.glb"], "wind.speed"),
    (["-o", "{d}/dir.glb"], "directory"),
])
def test_bad_input_one_line_exit_1_nothing_written(tmp_path: Path, capsys, args, words) -> None:
    (tmp_path / "bad.toml").write_text("[wind]\nspeed = -3\n")
    (tmp_path / "dir.glb").mkdir()
    before = sorted(tmp_path.iterdir())
    rc = main([a.format(d=tmp_path) for a in ["export", *args]])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and err.startswith("leafwind: error:") and words in err
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".usda", ".usdc", ".usdz", ".html"])
def test_export_makes_the_missing_folders_of_every_format(tmp_path: Path, capsys,
                                                          suffix: str) -> None:
    """``-o new/deeper/scene.SUFFIX`` makes the folders, as every writer does (a .usdz
    export used to fail: its packaging folder was made beside a folder not there yet)."""
    if suffix.startswith(".usd"):
        pytest.importorskip("pxr")
    out = tmp_path / "new" / "deeper" / f"scene{suffix}"
    assert main(["export", "-o", str(out), "--duration", "0.2", "--texture-size", "16"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert out.is_file() and out.stat().st_size > 0
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no temporary
