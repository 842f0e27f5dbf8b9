"""USD export: valid by USD's own validators, read back through USD's API equal to
leafwind's poses at and between time samples, atomic, and the bad-input contract."""

from __future__ import annotations

import itertools
import zipfile
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from leafwind.cli import main
from leafwind.errors import ExportError
from leafwind.export.usd import save_usd
from leafwind.motion import mat_petiole_straight
from leafwind.scene import Scene, SceneConfig
from leafwind.scene.config import parse_scene_config

pxr = pytest.importorskip("pxr", reason="usd-core is in the dev extra: pip install -e '.[dev]'")
from pxr import Usd, UsdGeom  # noqa: E402


def scene(**cfg) -> Scene:
    return Scene(parse_scene_config(cfg))


SCENES = {
    "default": lambda: Scene(SceneConfig()).with_(duration=1.0),
    "twig": lambda: scene(seed=3, duration=1.0, fps=30.0,
                          layout={"kind": "twig", "pairs": 3, "variation": 0.3}),
    "canopy200": lambda: scene(seed=5, duration=0.5, fps=24.0,
                               layout={"kind": "canopy", "count": 200}),
}


#: The exports read back: every scene with instanced branches (the default), and the
#: branch hierarchy of Xforms (``branches="xforms"``) for the scenes with several.
EXPORTS = [*SCENES, "twig/xforms", "canopy200/xforms"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("usd")
    files = {}
    for name in EXPORTS:
        scene_name, _, layout = name.partition("/")
        sc = SCENES[scene_name]()
        files[name] = (sc, save_usd(out / f"{name.replace('/', '_')}.usdc", sc,
                                    texture_resolution=64,
                                    branches=layout or "instanced")[-1])
    return files


# ------------------------------------------------------------------ reading back
def _mats(gf_matrices) -> np.ndarray:
    """Gf matrices (row vectors, translation in the last row) as column-vector (n, 4, 4)."""
    return np.array([np.array(m) for m in gf_matrices]).reshape(-1, 4, 4).transpose(0, 2, 1)


def _instances(stage, code: float) -> np.ndarray:
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/leaves"))
    return _mats(inst.ComputeInstanceTransformsAtTime(Usd.TimeCode(code), Usd.TimeCode(code)))


def _branches(stage, sc: Scene, code: float) -> np.ndarray:
    """Every branch's world frame (B, 4, 4) read back: from the branch instancer (its
    bark scale divided out) or from the Xform hierarchy, whichever the stage has."""
    n_b = len(sc.rig.branches)
    prim = stage.GetPrimAtPath("/leafwind/branches")
    if prim:
        m = _mats(UsdGeom.PointInstancer(prim).ComputeInstanceTransformsAtTime(
            Usd.TimeCode(code), Usd.TimeCode(code)))
        r = 0.5 * sc.rig.branches.thickness
        m[:, :3, :3] /= np.stack([r, r, sc.rig.branches.length], -1)[:, None, :]
        return m
    by_index = {}
    for prim in stage.Traverse():
        if prim.GetName().startswith("branch_"):
            by_index[int(prim.GetName()[7:])] = prim
    assert sorted(by_index) == list(range(n_b))
    return _mats([UsdGeom.Xformable(by_index[b]).ComputeLocalToWorldTransform(
        Usd.TimeCode(code)) for b in range(n_b)])


def _reference(sc: Scene, times):
    """Per instance (laminae, then petioles) and per branch, (n, T, 4, 4), from Poses."""
    poses = sc.poses(times)
    s = sc.leaf_scale
    scale = np.zeros((len(s), 1, 4, 4))
    scale[:, 0, [0, 1, 2], [0, 1, 2]] = s[:, None]
    scale[:, 0, 3, 3] = 1.0
    local = poses.local.copy()
    local[..., :3, 3] /= s[:, None, None]
    petiole = scale @ mat_petiole_straight(local, sc.leaf_spec.petiole_length)
    leaves = np.concatenate([poses.world @ scale, poses.base @ petiole])
    return leaves, poses.branch


def _size(sc: Scene) -> float:
    pos = sc.poses(np.zeros(1)).world[:, 0, :3, 3]
    return max(1e-3, float(np.ptp(pos, axis=0).max()), float(sc.rig.branches.length.max()))


def _err(a: np.ndarray, b: np.ndarray, size: float) -> float:
    """Largest difference, translations relative to the scene's size."""
    return max(float(np.abs(a[..., :3, :3] - b[..., :3, :3]).max()),
               float(np.abs(a[..., :3, 3] - b[..., :3, 3]).max()) / size)


def _lerp_trs(m: np.ndarray, u: float) -> np.ndarray:
    """Linear interpolation of (n, 2, 4, 4) TRS matrices (lerp T and S, slerp R)."""
    out = np.tile(np.eye(4), (m.shape[0], 1, 1))
    for i in range(m.shape[0]):
        sc = np.linalg.norm(m[i, :, :3, :3], axis=1)               # column norms (2, 3)
        rots = Rotation.from_matrix(m[i, :, :3, :3] / sc[:, None, :])
        r = Slerp([0.0, 1.0], rots)([u]).as_matrix()[0]
        out[i, :3, :3] = r * ((1 - u) * sc[0] + u * sc[1])[None, :]
        out[i, :3, 3] = (1 - u) * m[i, 0, :3, 3] + u * m[i, 1, :3, 3]
    return out


def _branch_between(sc: Scene, times: np.ndarray, k: int, u: float, stage) -> np.ndarray:
    """Branch worlds between samples: instanced, each world frame interpolates linearly;
    as Xforms, each branch's transform in its parent does."""
    world = sc.poses(times[k:k + 2]).branch                          # (B, 2, 4, 4)
    if stage.GetPrimAtPath("/leafwind/branches"):
        return _lerp_trs(world, u)
    parent = sc.rig.branches.parent
    local = np.empty_like(world)
    for b in range(len(parent)):
        pw = world[parent[b]] if parent[b] >= 0 else np.tile(np.eye(4), (2, 1, 1))
        local[b] = np.linalg.inv(pw) @ world[b]
    lerped = _lerp_trs(local, u)
    out = np.empty_like(lerped)
    for b in range(len(parent)):  # parents come first in leafwind's branch order
        out[b] = lerped[b] if parent[b] < 0 else out[parent[b]] @ lerped[b]
    return out


# ------------------------------------------------------------------ tests
def _validation_errors(stage) -> list[str]:
    try:
        from pxr import UsdValidation
    except ImportError:  # older usd-core: the compliance checker
        from pxr import UsdUtils

        checker = UsdUtils.ComplianceChecker(rootPackageOnly=False, skipVariants=False)
        checker.CheckCompliance(stage.GetRootLayer().realPath)
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    assert len(validators) >= 10
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [e.GetMessage() for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd", ".usdz"])
def test_stage_opens_and_usd_validators_report_no_errors(tmp_path, suffix):
    sc = SCENES["twig"]()
    written = save_usd(tmp_path / f"twig{suffix}", sc, texture_resolution=64)
    stage = Usd.Stage.Open(str(written[-1]))
    assert stage, f"Usd.Stage.Open failed on {written[-1]}"
    assert _validation_errors(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 30.0 and stage.GetFramesPerSecond() == 30.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 30.0)
    assert stage.GetDefaultPrim().GetPath() == "/leafwind"
    head = written[-1].read_bytes()[:8]
    if suffix == ".usda":
        assert head.startswith(b"#usda")
    elif suffix in (".usdc", ".usd"):          # crate by default for .usd
        assert head == b"PXR-USDC"
    else:                                      # one package, the texture inside
        assert len(written) == 1
        names = zipfile.ZipFile(written[-1]).namelist()
        assert names[0] == "twig.usdc" and any(n.endswith(".png") for n in names)
        from pxr import UsdShade

        tex = UsdShade.Shader(stage.GetPrimAtPath("/leafwind/Looks/leaf/texture"))
        resolved = tex.GetInput("file").Get().resolvedPath
        assert resolved.startswith(f"{written[-1]}[") and resolved.endswith(".png]")


def test_validators_catch_a_broken_stage(tmp_path):
    """The check above can fail: a stage without its up axis and units is reported."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "bad.usda"))
    UsdGeom.Xform.Define(stage, "/bad")
    stage.Save()
    assert _validation_errors(Usd.Stage.Open(str(tmp_path / "bad.usda")))


@pytest.mark.parametrize("name", EXPORTS)
def test_read_back_equals_leafwind_poses_at_every_sample(exported, name):
    sc, path = exported[name]
    stage = Usd.Stage.Open(str(path))
    n_keys = round(sc.config.duration * sc.config.fps) + 1
    times = np.arange(n_keys) / sc.config.fps
    leaves, branches = _reference(sc, times)
    size = _size(sc)
    worst = 0.0
    for k in range(n_keys):
        worst = max(worst, _err(_instances(stage, k), leaves[:, k], size),
                    _err(_branches(stage, sc, k), branches[:, k], size))
    assert worst < 1e-5


def _between(sc: Scene, stage):
    """Largest error between samples of laminae + branches and of petioles (rotation and
    position; stretch), and the largest change of a petiole's stretch over one sample."""
    times = np.arange(round(sc.config.duration * sc.config.fps) + 1) / sc.config.fps
    leaves, _ = _reference(sc, times)
    size = _size(sc)
    n = sc.n_leaves
    lam = pet = stretch_err = 0.0
    for k, u in ((0, 0.5), (3, 0.25), (len(times) - 2, 0.8)):
        ref = _lerp_trs(leaves[:, k:k + 2], u)
        got = _instances(stage, k + u)
        lam = max(lam, _err(got[:n], ref[:n], size),
                  _err(_branches(stage, sc, k + u),
                       _branch_between(sc, times, k, u, stage), size))
        norm_g = np.linalg.norm(got[n:, :3, :3], axis=1)
        norm_r = np.linalg.norm(ref[n:, :3, :3], axis=1)
        unit_g, unit_r = got[n:].copy(), ref[n:].copy()
        unit_g[:, :3, :3] /= norm_g[:, None, :]
        unit_r[:, :3, :3] /= norm_r[:, None, :]
        pet = max(pet, _err(unit_g, unit_r, size))
        stretch_err = max(stretch_err, float(np.abs(norm_g - norm_r).max()))
    scales = np.linalg.norm(leaves[n:, :, :3, 2], axis=-1)                 # (L, T)
    return lam, pet, stretch_err, float(np.abs(np.diff(scales, axis=1)).max())


@pytest.mark.parametrize("name", EXPORTS)
def test_read_back_between_samples_is_linear_interpolation(exported, name):
    """Velocities and angular velocities make USD's extrapolation from the sample before
    equal to lerp / slerp towards the next sample; a petiole's stretch (scales, which USD
    does not extrapolate) holds the earlier sample's, off by at most its one-step change."""
    sc, path = exported[name]
    lam, pet, stretch_err, step = _between(sc, Usd.Stage.Open(str(path)))
    assert lam < 1e-5 and pet < 1e-5
    assert stretch_err <= step * 1.0001 + 1e-7


def test_without_velocities_everything_interpolates_linearly(tmp_path):
    sc = SCENES["twig"]()
    path = save_usd(tmp_path / "nv.usdc", sc, velocities=False, texture_resolution=32)[-1]
    stage = Usd.Stage.Open(str(path))
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/leaves"))
    assert not inst.GetVelocitiesAttr().HasAuthoredValue()
    lam, pet, stretch_err, step = _between(sc, stage)
    assert lam < 1e-5 and pet < 1e-5 and stretch_err < 1e-5 < step


def test_instancer_layout(exported):
    sc, path = exported["canopy200"]
    stage = Usd.Stage.Open(str(path))
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/leaves"))
    n = sc.n_leaves
    assert list(inst.GetIdsAttr().Get()) == list(range(2 * n))
    assert list(inst.GetProtoIndicesAttr().Get()) == [0] * n + [1] * n
    leaf = UsdGeom.PrimvarsAPI(inst).GetPrimvar("leafwind:leaf").Get()
    assert list(leaf) == list(range(n)) * 2
    targets = [str(p) for p in inst.GetPrototypesRel().GetTargets()]
    assert targets == ["/leafwind/leaves/Prototypes/lamina", "/leafwind/leaves/Prototypes/petiole"]
    samples = inst.GetPositionsAttr().GetTimeSamples()
    assert samples == [float(k) for k in range(13)]
    for attr in (inst.GetOrientationsfAttr(), inst.GetScalesAttr(), inst.GetVelocitiesAttr(),
                 inst.GetAngularVelocitiesAttr()):
        assert attr.GetTimeSamples() == samples
    assert not inst.GetOrientationsAttr().HasAuthoredValue()
    # Signs continuous between samples.
    q = np.array([np.array([[*x.GetImaginary(), x.GetReal()] for x in
                            inst.GetOrientationsfAttr().Get(Usd.TimeCode(c))]) for c in samples])
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) >= 0)
    # The leaf's size: lamina scales are Scene.leaf_scale.
    s = np.array(inst.GetScalesAttr().Get(Usd.TimeCode(0)))
    assert np.allclose(s[:n], sc.leaf_scale[:, None], rtol=1e-6)
    # The petiole stretches along its own axis only, by a few per cent at most.
    stretch = s[n:, 2] / s[n:, 0]
    assert np.all(np.abs(stretch - 1) < 0.05) and np.ptp(stretch) > 0


def test_materials_preview_surface_textured_cut_out(tmp_path):
    from pxr import UsdShade

    path = save_usd(tmp_path / "t.usda", SCENES["twig"](), texture_resolution=32)
    png, usda = path
    assert png.name.startswith("t.usda.leaf.") and png.read_bytes()[:4] == b"\x89PNG"
    stage = Usd.Stage.Open(str(usda))
    lamina = stage.GetPrimAtPath("/leafwind/leaves/Prototypes/lamina")
    assert UsdGeom.Mesh(lamina).GetDoubleSidedAttr().Get() is True
    mat, _ = UsdShade.MaterialBindingAPI(lamina).ComputeBoundMaterial()
    surface = mat.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
    assert surface.GetInput("opacityThreshold").Get() == 0.5
    tex = surface.GetInput("opacity").GetConnectedSources()[0][0].source
    texture = UsdShade.Shader(tex.GetPrim())
    assert texture.GetIdAttr().Get() == "UsdUVTexture"
    assert texture.GetInput("file").Get().resolvedPath == str(png)
    st = UsdGeom.PrimvarsAPI(lamina).GetPrimvar("st").Get()
    assert len(st) == len(UsdGeom.Mesh(lamina).GetPointsAttr().Get())
    assert UsdGeom.Mesh(lamina).GetSubdivisionSchemeAttr().Get() == "none"


def _loop_scene() -> Scene:
    return scene(seed=2, duration=12.0, fps=5.0, wind={"gustiness": 0.0},
                 layout={"kind": "twig", "pairs": 1},
                 motion={"x": {"period": 4.0}, "y": {"period": 6.0}, "r": {"period": 12.0}})


def test_looping_scene_ends_on_its_first_sample(tmp_path):
    sc = _loop_scene()
    stage = Usd.Stage.Open(str(save_usd(tmp_path / "loop.usda", sc, texture_resolution=32)[-1]))
    assert stage.GetRootLayer().customLayerData["leafwind"]["loop"] is True
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/leaves"))
    for attr in (inst.GetPositionsAttr(), inst.GetScalesAttr(), inst.GetVelocitiesAttr(),
                 inst.GetAngularVelocitiesAttr()):
        assert list(attr.Get(Usd.TimeCode(0))) == list(attr.Get(Usd.TimeCode(60)))
    q0 = inst.GetOrientationsfAttr().Get(Usd.TimeCode(0))
    q1 = inst.GetOrientationsfAttr().Get(Usd.TimeCode(60))
    assert all(a == b or a == -b for a, b in zip(q0, q1, strict=True))
    assert np.array_equal(_branches(stage, sc, 0), _branches(stage, sc, 60))
    assert np.array_equal(_instances(stage, 0), _instances(stage, 60))


@pytest.mark.parametrize("window", [None, 4])
def test_key_reduction_stays_within_tolerance(tmp_path, monkeypatch, window):
    """Samples drop where every leaf and every attribute is reproduced (at 240 fps and
    1 mm, as fluttering leaves need); read back at every original key and between keys,
    every instance is within the tolerance."""
    import leafwind.export.usd as usd

    if window is not None:  # several windows of keys: as a large scene is reduced
        monkeypatch.setattr(usd, "_REDUCE_KEYS", 60 * window)
    tol = 1e-3
    # The rigid motion: with flutter (content to ~10 Hz, independent per leaf) one of the
    # 60 leaves needs almost every key at 1 mm, so the shared samples keep them all.
    sc = scene(seed=5, duration=0.5, fps=240.0, layout={"kind": "canopy", "count": 60},
               motion={"flutter": 0.0, "bend": 0.0})
    full = Usd.Stage.Open(str(save_usd(tmp_path / "f.usdc", sc, texture_resolution=32)[-1]))
    stage = Usd.Stage.Open(str(save_usd(tmp_path / "r.usdc", sc, tolerance=tol,
                                        texture_resolution=32)[-1]))
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/leaves"))
    samples = inst.GetPositionsAttr().GetTimeSamples()
    assert samples[0] == 0 and samples[-1] == 120 and len(samples) < 121
    # One set of samples: USD reads orientations and scales at the positions' sample.
    for attr in (inst.GetVelocitiesAttr(), inst.GetExtentAttr(), inst.GetOrientationsfAttr(),
                 inst.GetAngularVelocitiesAttr(), inst.GetScalesAttr()):
        assert attr.GetTimeSamples() == samples
    times = np.arange(121) / 240.0
    leaves, branches = _reference(sc, times)
    lam = lam_rot = br = between = 0.0
    for k in range(121):  # every original key: many are not samples any more
        got = _instances(stage, k)
        lam = max(lam, np.abs(got[..., :3, 3] - leaves[:, k, :3, 3]).max())
        cols = np.linalg.norm(leaves[:, k, :3, :3], axis=1, keepdims=True)  # the scales
        lam_rot = max(lam_rot, np.abs((got[..., :3, :3] - leaves[:, k, :3, :3]) / cols).max())
        br = max(br, np.abs(_branches(stage, sc, k)[..., :3, 3]
                            - branches[:, k, :3, 3]).max())
        if k < 120:
            between = max(between, np.abs(_instances(stage, k + 0.5)
                                          - _instances(full, k + 0.5)).max())
    assert lam <= tol * 1.001 and br <= 8 * tol
    assert lam_rot <= 1.001 * tol   # an angle ≤ tol rad moves a unit column by ≤ tol
    assert between <= 2.001 * tol


def test_chunks_do_not_change_the_stage(tmp_path, monkeypatch):
    import leafwind.export.usd as usd

    sc = SCENES["twig"]()
    whole = save_usd(tmp_path / "whole.usda", sc, texture_resolution=32)[-1].read_text()
    monkeypatch.setattr(usd, "_WINDOW_KEYS", 7)   # one key at a time
    chunked = save_usd(tmp_path / "chunk.usda", sc, texture_resolution=32)[-1].read_text()
    assert chunked.replace("chunk.usda", "whole.usda") == whole


def test_progress_reports_every_sample(tmp_path, monkeypatch):
    import leafwind.export.usd as usd

    monkeypatch.setattr(usd, "_WINDOW_KEYS", 140)   # 10 keys at a time: 12 instances, 1 branch
    calls = []
    save_usd(tmp_path / "p.usdc", SCENES["twig"](), texture_resolution=32,
             progress=lambda d, t: calls.append((d, t)))
    assert calls[0] == (0, 31) and calls[-1] == (31, 31) and len(calls) >= 4
    assert all(a[0] < b[0] for a, b in itertools.pairwise(calls))


@pytest.mark.parametrize("kwargs, match", [
    ({"tolerance": -1.0}, "tolerance"), ({"fps": 0}, "fps"), ({"loop": "yes"}, "loop"),
    ({"texture_resolution": 4}, "texture_resolution"), ({"loop": True}, "whole multiple"),
    ({"branches": "nested"}, "branches must be 'instanced' or 'xforms'"),
])
def test_bad_options_raise_export_error_and_write_nothing(tmp_path, kwargs, match):
    with pytest.raises(ExportError, match=match):
        save_usd(tmp_path / "x.usda", SCENES["default"](), **kwargs)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".usda", ".usdz"])
def test_older_files_stay_when_the_export_is_interrupted(tmp_path, monkeypatch, suffix):
    """Ctrl-C while USD writes: the older stage and texture stay, no temporary is left."""
    import leafwind.export.usd as usd

    out = tmp_path / f"s{suffix}"
    first = save_usd(out, SCENES["twig"](), texture_resolution=32)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(p.name for p in first) == sorted(before)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(usd, "_export", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_usd(out, SCENES["twig"](), texture_resolution=64)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


# ------------------------------------------------------------------ CLI
def test_cli_export_usda_is_the_api(tmp_path, capsys):
    out = tmp_path / "scene.usda"
    assert main(["export", "-o", str(out), "--duration", "0.5", "--fps", "12", "--seed", "4",
                 "--texture-size", "32"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed
    from leafwind.scene import load_scene

    api = save_usd(tmp_path / "api" / "scene.usda", load_scene().with_(seed=4), duration=0.5,
                   fps=12.0, texture_resolution=32)
    assert out.read_text() == api[-1].read_text()
    stage = Usd.Stage.Open(str(out))
    assert stage.GetRootLayer().customLayerData["leafwind"]["seed"] == 4
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == sorted(
        p.name for p in api)


def test_cli_export_usdz_with_tolerance(tmp_path):
    out = tmp_path / "s.usdz"
    assert main(["export", "-o", str(out), "--duration", "1", "--fps", "10",
                 "--tolerance", "1e-4", "--texture-size", "32"]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["s.usdz"]   # no temporary left
    assert _validation_errors(Usd.Stage.Open(str(out))) == []


@pytest.mark.parametrize("args, words", [
    (["-o", "{d}/x.usdx"], "--output must be a .glb, .gltf, .usda, .usdc, .usd or .usdz file"),
    (["-o", "{d}/x.usd", "--fps", "0"], "fps"),
    (["-o", "{d}/dir.usda"], "directory"),
    (["-o", "{d}/file.txt/x.usdz"], "cannot write"),
    (["-o", "{d}/x.usdc", "--loop"], "whole multiple"),
    (["-o", "{d}/x.glb", "--usd-branches", "xforms"],
     "--usd-branches must be left out for a glTF or web output"),
])
def test_cli_bad_input_one_line_exit_1_nothing_written(tmp_path: Path, capsys, args, words):
    (tmp_path / "dir.usda").mkdir()
    (tmp_path / "file.txt").write_text("a file, not a folder")
    before = sorted(tmp_path.rglob("*"))
    rc = main([a.format(d=tmp_path) for a in ["export", *args]])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and err.startswith("leafwind: error:") and words in err
    assert sorted(tmp_path.rglob("*")) == before


def test_without_usd_core_the_install_line_before_any_work(tmp_path, capsys, monkeypatch):
    import sys

    for name in [m for m in sys.modules if m == "pxr" or m.startswith("pxr.")]:
        monkeypatch.setitem(sys.modules, name, None)   # as if usd-core were not installed
    rc = main(["export", "-o", str(tmp_path / "x.usdc"), "--duration", "0.5"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert "pip install 'leafwind[usd]'" in err
    assert list(tmp_path.iterdir()) == []


def test_past_the_memory_budget_refused_before_any_work(tmp_path, capsys):
    """USD holds every sample until written: a long clip is refused with the figure."""
    toml = tmp_path / "s.toml"
    toml.write_text('[layout]\nkind = "canopy"\ncount = 500\n')
    rc = main(["export", str(toml), "-o", str(tmp_path / "x.usdc"), "--duration", "3600",
               "--max-memory", "64M"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert "export would need about " in err and "time samples of 500 leaves" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    from leafwind._budget import BudgetError

    with pytest.raises(BudgetError, match="over the work budget of 10"):
        save_usd(tmp_path / "y.usda", SCENES["twig"](), max_leaf_frames=10)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_instancer_extent_bounds_every_leaf(exported):
    """The sampled extent holds every prototype point of every instance (placed by USD's
    own instance transforms), at and between samples, and is not loose."""
    sc, path = exported["canopy200"]
    stage = Usd.Stage.Open(str(path))
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/leaves"))
    assert inst.GetExtentAttr().GetTimeSamples() == inst.GetPositionsAttr().GetTimeSamples()
    n = sc.n_leaves
    protos = [np.array(UsdGeom.Mesh(stage.GetPrimAtPath(f"/leafwind/leaves/Prototypes/{p}"))
                       .GetPointsAttr().Get()) for p in ("lamina", "petiole")]
    for code in (0.0, 2.5, 12.0):
        lo, hi = np.array(inst.GetExtentAttr().Get(Usd.TimeCode(code)))
        m = _instances(stage, code)
        pts = np.concatenate([
            np.einsum("nij,pj->npi", m[sl], np.c_[p, np.ones(len(p))])[..., :3].reshape(-1, 3)
            for p, sl in zip(protos, (slice(0, n), slice(n, 2 * n)), strict=True)])
        assert np.all(lo <= pts.min(0)) and np.all(pts.max(0) <= hi)
        assert np.all(pts.min(0) - lo < 0.1) and np.all(hi - pts.max(0) < 0.1)


def test_branch_prims_nest_as_leafwinds_hierarchy(exported):
    sc, path = exported["canopy200/xforms"]
    stage = Usd.Stage.Open(str(path))
    parent = sc.rig.branches.parent
    found = 0
    for prim in stage.Traverse():
        name = prim.GetName()
        if not name.startswith("branch_"):
            continue
        b = int(name[7:])
        above = prim.GetParent()
        want = "leafwind" if parent[b] < 0 else f"branch_{parent[b]}"
        assert above.GetName() == want
        assert prim.GetTypeName() == "Xform"
        bark = prim.GetChild("bark")
        assert bark.GetTypeName() == "Mesh"
        scale = UsdGeom.Xformable(bark).GetLocalTransformation()
        r = 0.5 * sc.rig.branches.thickness[b]
        assert np.allclose(np.diag(np.array(scale))[:3], [r, r, sc.rig.branches.length[b]],
                           rtol=1e-6)
        found += 1
    assert found == len(parent) and np.any(parent >= 0)


def test_odd_frame_rate_and_upper_case_suffix(tmp_path):
    out = tmp_path / "S.USDA"
    written = save_usd(out, SCENES["twig"](), duration=0.5, fps=29.97, texture_resolution=32)
    assert written[-1] == out and out.read_bytes().startswith(b"#usda")
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == 29.97 and stage.GetEndTimeCode() == 15
    assert _validation_errors(stage) == []


def test_branch_instancer_layout(exported):
    """Instanced branches: one bark prototype per taper, ids and the parent primvar
    give leafwind's branch index and hierarchy, scales (radius, radius, length) static,
    every attribute on the positions' samples, and the extent holds every bark point."""
    sc, path = exported["canopy200"]
    stage = Usd.Stage.Open(str(path))
    assert not any(p.GetName().startswith("branch_") for p in stage.Traverse())
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/leafwind/branches"))
    br = sc.rig.branches
    n_b = len(br)
    from leafwind.export._bake import bark_tapers

    tapers = bark_tapers(sc)
    targets = [str(p) for p in inst.GetPrototypesRel().GetTargets()]
    assert targets == [f"/leafwind/branches/Prototypes/bark_{j}"
                       for j in range(np.unique(tapers).size)]
    index = np.array(inst.GetProtoIndicesAttr().Get())
    assert np.array_equal(np.unique(tapers)[index], tapers)
    assert list(inst.GetIdsAttr().Get()) == list(range(n_b))
    parent = UsdGeom.PrimvarsAPI(inst).GetPrimvar("leafwind:parent").Get()
    assert list(parent) == list(br.parent) and np.any(br.parent >= 0)
    assert not inst.GetScalesAttr().GetTimeSamples()
    r = 0.5 * br.thickness
    np.testing.assert_allclose(np.array(inst.GetScalesAttr().Get()),
                               np.stack([r, r, br.length], -1), rtol=1e-6)
    samples = inst.GetPositionsAttr().GetTimeSamples()
    assert samples == [float(k) for k in range(13)]
    for attr in (inst.GetOrientationsfAttr(), inst.GetVelocitiesAttr(),
                 inst.GetAngularVelocitiesAttr(), inst.GetExtentAttr()):
        assert attr.GetTimeSamples() == samples
    protos = [np.array(UsdGeom.Mesh(stage.GetPrimAtPath(t)).GetPointsAttr().Get())
              for t in targets]
    for code in (0.0, 4.5, 12.0):
        lo, hi = np.array(inst.GetExtentAttr().Get(Usd.TimeCode(code)))
        m = _mats(inst.ComputeInstanceTransformsAtTime(Usd.TimeCode(code),
                                                       Usd.TimeCode(code)))
        pts = np.concatenate([(m[b] @ np.c_[protos[index[b]],
                                            np.ones(len(protos[index[b]]))].T)[:3].T
                              for b in range(n_b)])
        assert np.all(lo <= pts.min(0)) and np.all(pts.max(0) <= hi)
        assert np.all(pts.min(0) - lo < 0.1) and np.all(hi - pts.max(0) < 0.1)


def test_cli_usd_branches_xforms_is_the_api(tmp_path):
    out = tmp_path / "x.usda"
    assert main(["export", "-o", str(out), "--duration", "0.5", "--fps", "10",
                 "--texture-size", "32", "--usd-branches", "xforms"]) == 0
    from leafwind.scene import load_scene

    api = save_usd(tmp_path / "api" / "x.usda", load_scene(), duration=0.5, fps=10.0,
                   texture_resolution=32, branches="xforms")
    assert out.read_text() == api[-1].read_text()
    stage = Usd.Stage.Open(str(out))
    assert stage.GetPrimAtPath("/leafwind/branch_0") and not stage.GetPrimAtPath(
        "/leafwind/branches")
