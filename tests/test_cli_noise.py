"""`leafwind noise`: real runs on small sizes, files readable, bad input exits 1 with no file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from leafwind.cli import main
from leafwind.noise import fbm


def test_npy_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "n.npy"
    png = tmp_path / "n.png"
    rc = main(["noise", "--method", "mpd", "--beta", "2.0", "--levels", "12", "--count", "5",
               "--seed", "7", "--output", str(out), "--plot", str(png)])
    assert rc == 0
    x = np.load(out)
    assert x.shape == (5, 4097)
    # the CLI is the API: same seed, same bytes
    assert x.tobytes() == fbm(12, beta=2.0, size=5, rng=7).tobytes()
    text = capsys.readouterr().out
    assert "fitted beta" in text and "H =" in text
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[0] > 200 and img.shape[1] > 400
    assert (img.std(axis=(0, 1)) > 10).all()  # not a blank canvas


def test_csv_periodic(tmp_path: Path) -> None:
    out = tmp_path / "n.csv"
    assert main(["noise", "--method", "spectral", "--hurst", "0.3", "--levels", "8",
                 "--count", "3", "--seed", "1", "--periodic", "-o", str(out)]) == 0
    x = np.loadtxt(out, delimiter=",")
    assert x.shape == (3, 257)
    np.testing.assert_array_equal(x[:, 0], x[:, -1])


@pytest.mark.parametrize(
    "args",
    [
        ["--beta", "3.4"],
        ["--beta", "2", "--hurst", "0.5"],
        ["--beta", "2", "--method", "fft"],
        ["--beta", "2", "--levels", "0"],
        ["--beta", "2", "--count", "0"],
        ["--beta", "2", "--sigma", "-1"],
        ["--beta", "2", "--dtype", "int8"],
        ["--beta", "2", "--levels", "notanumber"],
        ["--beta", "2", "--plot", "x.jpg"],
        ["--beta", "2", "--nonsense"],
    ],
)
def test_bad_input_exit_1_one_line_no_file(tmp_path: Path, args: list[str]) -> None:
    out = tmp_path / "bad.npy"
    proc = subprocess.run(
        [sys.executable, "-m", "leafwind", "noise", *args, "-o", str(out)],
        capture_output=True, text=True, cwd=tmp_path, timeout=60,
    )
    assert proc.returncode == 1, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("leafwind: error:"), proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_suffix_keeps_old_file(tmp_path: Path) -> None:
    out = tmp_path / "keep.npy"
    out.write_bytes(b"old")
    assert main(["noise", "--beta", "9", "-o", str(out)]) == 1
    assert out.read_bytes() == b"old"


def test_version_and_help() -> None:
    for args in (["--version"], ["--help"], ["noise", "--help"]):
        proc = subprocess.run([sys.executable, "-m", "leafwind", *args],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0
        assert proc.stdout.strip()
