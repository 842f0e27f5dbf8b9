"""Jobs too big for the machine, and hostile input files: each is one line, exit 1, nothing
written, refused before the work (the layout is never built, the image never decoded).

Nothing here allocates much: refusals are exercised with small ``--max-memory`` values or
with scenes whose estimate is far past any machine's memory.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw

from leafwind import _budget as B
from leafwind.cli import main
from leafwind.scene import load_scene
from leafwind.scene.budget import poses_estimate, render_estimate

CANOPY_10M = '[layout]\nkind = "canopy"\ncount = 10000000\n'
CANOPY_500 = '[layout]\nkind = "canopy"\ncount = 500\n'


@pytest.fixture(autouse=True)
def _no_env_budget(monkeypatch):
    monkeypatch.delenv("LEAFWIND_MEMORY_BUDGET", raising=False)


@pytest.fixture
def never_build(monkeypatch):
    """Fail the test if a canopy layout is built: refusals must come before the work."""
    import leafwind.motion.layouts as layouts
    import leafwind.scene.scene as scene_mod

    def boom(*args, **kwargs):
        raise AssertionError("the layout was built before the budget was checked")

    monkeypatch.setattr(layouts, "canopy", boom)
    monkeypatch.setattr(scene_mod, "canopy", boom)


def _one_error(capsys) -> str:
    cap = capsys.readouterr()
    assert cap.err.count("\n") == 1 and cap.err.startswith("leafwind: error: "), cap.err
    return cap.err.removeprefix("leafwind: error: ").rstrip("\n")


def _run(*args) -> int:
    return main([str(a) for a in args])


def _scene(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------- 10^7 leaves, anywhere
@pytest.mark.parametrize("cmd", [
    ["scene", "check", "{f}"], ["poses", "{f}", "-o", "p.npz"], ["export", "{f}", "-o", "x.glb"],
    ["export", "{f}", "-o", "x.gltf"], ["export", "{f}", "-o", "x.usdc"],
    ["render", "{f}", "-o", "x.mp4"], ["view", "{f}"],
])
def test_ten_million_leaves_refused_before_building(tmp_path, capsys, monkeypatch, never_build,
                                                    cmd):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("DISPLAY", "")
    f = _scene(tmp_path, CANOPY_10M)
    before = _listing(tmp_path)
    # 32 GiB: refused on any machine (render alone would need about 60 GiB); the default
    # budget is the next test's.
    assert _run(*(str(f) if a == "{f}" else a for a in cmd), "--max-memory", "32G") == 1
    msg = _one_error(capsys)
    assert "10,000,000 leaves" in msg and "layout.count" in msg, msg
    assert "--max-memory" in msg or ".glb" in msg
    assert _listing(tmp_path) == before


def test_a_budget_message_names_the_flags_the_command_takes(tmp_path, capsys, never_build):
    f = _scene(tmp_path, CANOPY_10M)
    assert _run("poses", f, "-o", tmp_path / "p.npz") == 1
    msg = _one_error(capsys)
    assert msg.startswith("poses would need about ")
    assert " GiB of memory (" in msg or " TiB of memory (" in msg   # 10^7 leaves: ~1 TiB
    # poses streams: only the leaves set its memory, so only they are named (and the budget)
    assert msg.endswith("lower layout.count, or raise --max-memory")
    assert "this process may use, by " in msg  # where the default budget came from


# ------------------------------------------------- 500 leaves for an hour, or at 240 fps
@pytest.mark.parametrize("flags", [["--duration", "3600"], ["--fps", "240"]])
def test_long_poses_is_in_the_memory_budget(tmp_path, capsys, flags):
    f = _scene(tmp_path, CANOPY_500)
    out = tmp_path / "p.npz"
    out.write_bytes(b"older output")
    sc = load_scene(f)
    # poses streams: an hour of 500 leaves needs the memory of ten seconds of them.
    long = poses_estimate(sc, duration=3600.0) if flags[0] == "--duration" \
        else poses_estimate(sc, fps=240.0)
    assert long.memory == poses_estimate(sc).memory < 256 * 2**20
    # A budget it is still refused on leaves nothing written (the memory one, made tiny).
    assert _run("poses", f, "-o", out, *flags, "--max-memory", "16M") == 1
    assert "(--max-memory 16M)" in _one_error(capsys)
    assert out.read_bytes() == b"older output"
    # export holds its keys: the work budget refuses it, with its own flag.
    assert _run("export", f, "-o", tmp_path / "x.glb", *flags, "--max-leaf-frames", "1e6") == 1
    assert "over the work budget of 1,000,000" in _one_error(capsys)


def test_render_streams_so_its_memory_is_flat_in_the_duration(tmp_path, capsys):
    sc = load_scene(_scene(tmp_path, CANOPY_500))
    short, long = (render_estimate(sc, duration=d) for d in (10.0, 3600.0))
    assert short.memory == long.memory and long.leaf_frames == 500 * 108_000
    fast = render_estimate(sc, fps=240.0)
    assert fast.memory == short.memory
    # poses streams too: its estimate is flat in the frames.
    assert poses_estimate(sc, duration=3600.0).memory == poses_estimate(sc).memory
    # An hour of 500 leaves is far inside the default work budget; a GIF is not flat.
    assert long.leaf_frames < B.MAX_LEAF_FRAMES
    gif = render_estimate(sc, duration=3600.0, fmt="gif")
    assert gif.memory > 40 * 2**30
    f = tmp_path / "s.toml"
    assert _run("render", f, "-o", tmp_path / "x.gif", "--duration", "3600",
                "--max-memory", "4G") == 1
    msg = _one_error(capsys)
    assert "GIF frames ffmpeg holds" in msg and "an .mp4 streams" in msg
    assert msg.endswith("lower --duration or --fps, or raise --max-memory")
    assert _run("render", f, "-o", tmp_path / "x.mp4", "--duration", "3600",
                "--max-leaf-frames", "1e7") == 1
    assert "54,000,000 leaf-frames of work (500 leaves × 108,000 frames)" in _one_error(capsys)
    assert _listing(tmp_path) == ["s.toml"]


def test_glb_over_4_gib_is_refused_before_the_work(tmp_path, capsys):
    f = _scene(tmp_path, '[layout]\nkind = "canopy"\ncount = 100000\n')
    assert _run("export", f, "-o", tmp_path / "x.glb", "--duration", "3600",
                "--max-memory", "1P", "--max-leaf-frames", "1e13") == 1
    msg = _one_error(capsys)
    assert "a .glb can hold (its length is 32-bit)" in msg and "--tolerance" in msg
    assert msg.endswith("or write .gltf (with a .bin beside it)")


def test_view_refuses_before_it_needs_a_display(tmp_path, capsys, monkeypatch, never_build):
    monkeypatch.setenv("DISPLAY", "")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    f = _scene(tmp_path, CANOPY_500)
    assert _run("view", f, "--max-memory", "16M") == 1
    msg = _one_error(capsys)
    assert msg.startswith("view would need about ") and "--max-memory 16M" in msg


def test_bad_budget_flags(tmp_path, capsys):
    f = _scene(tmp_path, CANOPY_500)
    for cmd in (["scene", "check", f], ["poses", f, "-o", tmp_path / "p.npz"],
                ["render", f, "-o", tmp_path / "x.mp4"], ["export", f, "-o", tmp_path / "x.glb"],
                ["mesh", "-o", tmp_path / "m.obj"], ["noise", "-o", tmp_path / "n.npy"]):
        assert _run(*cmd, "--max-memory", "lots") == 1
        assert "--max-memory must be a size > 0 such as 4G" in _one_error(capsys)
    assert _run("render", f, "-o", tmp_path / "x.mp4", "--max-leaf-frames", "-3") == 1
    assert "--max-leaf-frames must be a count ≥ 1" in _one_error(capsys)
    assert _listing(tmp_path) == ["s.toml"]


# ---------------------------------------------------------------- scene check reports
def test_scene_check_reports_the_estimate(tmp_path, capsys):
    f = _scene(tmp_path, CANOPY_500)
    assert _run("scene", "check", f, "--max-memory", "2G") == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"{f}: ok: 500 leaves")
    est = out[1]
    assert est.startswith("estimate: render ") and "150,000 leaf-frames" in est
    assert "export " in est and "150,500 leaf-keys" in est and "poses " in est
    assert "budgets: memory 2 GiB (--max-memory 2G), work 1e+10 leaf-frames" in est
    # What check passes, the commands accept; what they refuse, check refuses.
    assert _run("scene", "check", f, "--max-memory", "64M") == 1
    assert "--max-memory 64M" in _one_error(capsys)


# ------------------------------------------------------------------------------ noise
def test_noise_counts_the_fit_in_its_estimate(tmp_path, capsys):
    out = tmp_path / "n.npy"
    # 2^16 samples (0.5 MiB) pass a 32 MiB budget; the fit's 64 bytes a sample do not.
    assert _run("noise", "--levels", "16", "--count", "8", "-o", out, "--max-memory",
                "32M") == 1
    msg = _one_error(capsys)
    assert "β and H fit:" in msg and "samples:" in msg and not out.exists()
    assert _run("noise", "--levels", "28", "--dtype", "float32", "-o", out,
                "--max-memory", "1G") == 1
    msg = _one_error(capsys)
    assert msg.startswith("noise would need about 1.06 GiB of memory (samples: 1 GiB")
    assert msg.endswith("lower --levels or --count, or raise --max-memory")


def test_noise_fits_a_bounded_prefix(tmp_path, capsys):
    out = tmp_path / "n.npy"
    assert _run("noise", "--levels", "21", "--seed", "3", "-o", out) == 0
    text = capsys.readouterr().out
    assert f"(1 series, first {B.FIT_MAX_SAMPLES:,} samples)" in text
    beta = float(text.split("fitted beta = ")[1].split()[0])
    assert abs(beta - 2.0) < 0.15
    assert np.load(out).shape == (1, 2**21 + 1)


# -------------------------------------------------------------------- hostile files
def _png_header_only(path: Path, w: int, h: int) -> None:
    """A valid 1-bit PNG of w × h, all zeros, compressed as it is written (a few hundred
    kilobytes on disk, never more than one row in memory)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    row = b"\x00" * (1 + (w + 7) // 8)
    comp = zlib.compressobj(9)
    idat = b"".join(comp.compress(row) for _ in range(h)) + comp.flush()
    with open(path, "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n")
        fh.write(chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 1, 0, 0, 0, 0)))
        fh.write(chunk(b"IDAT", idat))
        fh.write(chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def huge_png(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("png") / "huge.png"
    _png_header_only(p, 30000, 30000)
    return p


@pytest.fixture(scope="module")
def photo_9000(tmp_path_factory) -> Path:
    """A 9000 × 9000 leaf photo, palette PNG (81 MB in memory to draw, 100 KB on disk)."""
    p = tmp_path_factory.mktemp("photo") / "leaf9000.png"
    n = 9000
    im = Image.new("P", (n, n), 0)
    im.putpalette([240, 240, 235, 60, 110, 40] + [0] * 762)
    d = ImageDraw.Draw(im)
    d.ellipse((n * 0.3, n * 0.1, n * 0.7, n * 0.85), fill=1)
    d.rectangle((n * 0.49, n * 0.84, n * 0.51, n * 0.95), fill=1)
    im.save(p)
    del im, d
    return p


def test_huge_png_is_tiny_on_disk_and_refused_from_its_header(huge_png, tmp_path, capsys):
    assert huge_png.stat().st_size < 1_000_000
    with pytest.raises(Image.DecompressionBombError):  # Pillow's own refusal, a traceback
        Image.open(huge_png)
    out = tmp_path / "m.obj"
    for flag in ("--image", "--texture"):
        assert _run("mesh", "-o", out, flag, huge_png) == 1
        msg = _one_error(capsys)
        assert f"image {str(huge_png)!r} has more than" in msg
        assert "Pillow's decompression-bomb limit" in msg and "100,000,000 pixels" in msg
    assert not out.exists()


def test_pixel_limit_from_the_header_below_pillows_own(tmp_path, capsys, monkeypatch):
    # 12000 × 9000 = 108 Mpx: over leafwind's limit, under Pillow's bomb error (179 Mpx),
    # so the count comes from the header and no Pillow warning reaches stderr.
    p = tmp_path / "big.png"
    _png_header_only(p, 12000, 9000)
    assert _run("mesh", "-o", tmp_path / "m.obj", "--image", p) == 1
    msg = _one_error(capsys)
    assert msg.endswith("has 12000×9000 = 108,000,000 pixels, over the limit of "
                        "100,000,000 pixels")
    for key in ("photo", "texture"):
        f = _scene(tmp_path, f'[leaf]\n{key} = "big.png"\n')
        assert _run("scene", "check", f) == 1
        msg = _one_error(capsys)
        assert msg.startswith(f"{f}: leaf.{key}: ") and "108,000,000 pixels" in msg


def test_a_9000_pixel_photo_is_traced_at_the_working_size(photo_9000, tmp_path):
    """Traced under an address-space limit the old full-size float64 path (6.9 GB) could
    never fit in: the photo is decoded once (1 byte a pixel, palette) and reduced."""
    out = tmp_path / "leaf.obj"
    code = ("import resource, sys\n"
            "resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n"
            "from leafwind.cli import main\n"
            f"sys.exit(main(['mesh', '-o', {str(out)!r}, '--image', {str(photo_9000)!r},"
            " '--max-memory', '2G']))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "120 key points" in proc.stdout or "key points" in proc.stdout
    assert out.exists()
    from leafwind._inputs import load_rgba

    arr, factor = load_rgba(photo_9000, max_side=B.PHOTO_WORKING_SIDE)
    assert factor == 5 and arr.shape == (1800, 1800, 4)


def test_the_trace_reports_source_pixels(tmp_path):
    from leafwind.geometry.image import outline_from_image

    # The same leaf at 600 px and at 2400 px: the big one is traced at 1200 px (f = 2)
    # and reports its scale and points in its own pixels.
    def leaf(n: int) -> Path:
        im = Image.new("L", (n, n), 240)
        d = ImageDraw.Draw(im)
        d.ellipse((n * 0.3, n * 0.1, n * 0.7, n * 0.85), fill=60)
        d.rectangle((n * 0.49, n * 0.84, n * 0.51, n * 0.95), fill=60)  # a stalk: the base
        p = tmp_path / f"l{n}.png"
        im.save(p)
        return p

    small, big = outline_from_image(leaf(600)), outline_from_image(leaf(2400))
    assert big.scale == pytest.approx(small.scale / 4, rel=0.02)
    np.testing.assert_allclose(big.origin, small.origin * 4, atol=12)
    assert big.petiole_length == pytest.approx(small.petiole_length, rel=0.05)
    # The attachment is at the stalk's end, the tip at the ellipse's top: source pixels.
    tip = big.to_pixels(big.outline[np.argmax(big.outline[:, 1])])
    np.testing.assert_allclose(tip, [1200, 240], atol=40)  # the top of the ellipse is flat
    assert 1190 < big.origin[0] < 1210 and 1900 < big.origin[1] < 2100


@pytest.mark.parametrize("kind", ["dev-zero", "symlink", "fifo", "folder", "too-big",
                                  "suffix"])
def test_outline_files_are_checked_before_they_are_read(tmp_path, capsys, kind):
    p = {"dev-zero": Path("/dev/zero"), "symlink": tmp_path / "z.csv",
         "fifo": tmp_path / "f.csv", "folder": tmp_path / "d.csv",
         "too-big": tmp_path / "big.csv", "suffix": tmp_path / "x.dat"}[kind]
    if kind == "symlink":
        p.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(p)  # opening it would block forever: it must not be opened
    elif kind == "folder":
        p.mkdir()
    elif kind == "too-big":
        with open(p, "wb") as fh:  # sparse: no disk, no memory
            fh.truncate(3 * B.OUTLINE_MAX_BYTES)
    elif kind == "suffix":
        p.write_text("0,0\n1,0\n0,1\n")
    expected = {"dev-zero": "must end in .csv, .txt, .tsv, .json or .svg",
                "symlink": "must be a regular file, got a character device",
                "fifo": "must be a regular file, got a FIFO (pipe)",
                "folder": "must be a regular file, got a folder",
                "too-big": "is 24 MiB, over the limit of 8 MiB",
                "suffix": "must end in .csv"}[kind]
    out = tmp_path / "m.obj"
    assert _run("mesh", "-o", out, "--outline", p) == 1
    assert expected in _one_error(capsys)
    f = _scene(tmp_path, f'[leaf]\noutline = "{p}"\n')
    for cmd in (["scene", "check", f], ["poses", f, "-o", tmp_path / "p.npz"],
                ["render", f, "-o", tmp_path / "x.mp4"], ["export", f, "-o", tmp_path / "x.glb"]):
        assert _run(*cmd) == 1
        msg = _one_error(capsys)
        assert msg.startswith(f"{f}: leaf.outline: ") and expected in msg, msg
    assert not out.exists() and not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize(("key", "flag"), [("photo", "--image"), ("texture", "--texture")])
def test_image_files_are_checked_before_they_are_read(tmp_path, capsys, key, flag):
    link = tmp_path / "z.png"
    link.symlink_to("/dev/zero")
    for p, expected in ((Path("/dev/zero"), "must end in .png, .jpg"),
                        (link, "must be a regular file, got a character device")):
        assert _run("mesh", "-o", tmp_path / "m.obj", flag, p) == 1
        assert expected in _one_error(capsys)
        f = _scene(tmp_path, f'[leaf]\n{key} = "{p}"\n')
        assert _run("scene", "check", f) == 1
        msg = _one_error(capsys)
        assert msg.startswith(f"{f}: leaf.{key}: ") and expected in msg, msg


def test_outline_point_limit(tmp_path, capsys):
    n = B.OUTLINE_MAX_POINTS + 1
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.column_stack([0.02 * np.sin(t), 0.04 * (1 - np.cos(t))])
    csv = tmp_path / "many.csv"
    csv.write_text("\n".join(f"{u:.6f},{v:.6f}" for u, v in pts))
    assert csv.stat().st_size < B.OUTLINE_MAX_BYTES
    js = tmp_path / "many.json"
    js.write_text("[" + ",".join(f"[{u:.6f},{v:.6f}]" for u, v in pts) + "]")
    for p in (csv, js):
        assert _run("mesh", "-o", tmp_path / "m.obj", "--outline", p) == 1
        msg = _one_error(capsys)
        assert "over the limit of 100,000" in msg or "more than 100,000 points" in msg, msg


def test_a_million_point_outline_rasterises_in_bounded_memory():
    """The coverage raster crosses scanlines edge by edge: no (lines × points) array."""
    import tracemalloc

    from leafwind.geometry.texture import texture_alpha
    from leafwind.geometry.uv import TextureFrame

    k = 1_000_000
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    ring = np.column_stack([0.02 * np.sin(t), 0.04 * (1 - np.cos(t))])
    frame = TextureFrame.around(ring)
    tracemalloc.start()
    try:
        alpha = texture_alpha(ring, (512, 256), frame)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # A dense (2048 lines × 10^6 points) float64 array alone would be 16 GB.
    assert peak < 400 * 2**20, peak
    inside = np.pi * 0.02 * 0.04 / (frame.width * frame.height)
    assert alpha.mean() == pytest.approx(inside, rel=0.01)
