"""Blender's own glTF importer reads the export as leafwind means it (``make check-blender``).

Runs only where ``blender`` is on PATH (Debian: ``apt-get install blender python3-numpy``);
about 2 s. The check itself is tools/blender_check.py, the expectations tools/blender_expect.py.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"

BLENDER = shutil.which("blender")
pytestmark = pytest.mark.skipif(BLENDER is None, reason="blender is not installed")


def _expect_module():
    spec = importlib.util.spec_from_file_location("blender_expect", TOOLS / "blender_expect.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _blender(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                           "--python", str(TOOLS / "blender_check.py"), "--", *args],
                          capture_output=True, text=True, timeout=120)


def test_blender_imports_hierarchy_keys_and_poses(tmp_path):
    glb = tmp_path / "canopy.glb"
    _expect_module().write_expected(glb)
    proc = _blender(str(glb))
    assert "VERDICT: PASS" in proc.stdout, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert proc.returncode == 0
    assert sum(line.startswith("ok   ") for line in proc.stdout.splitlines()) == 6


def test_blender_check_can_fail(tmp_path):
    glb = tmp_path / "canopy.glb"
    path = _expect_module().write_expected(glb)
    doc = json.loads(path.read_text())
    doc["frames"] = [f + 1 for f in doc["frames"]]  # matrices of other frames
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    proc = _blender(str(glb), str(bad))
    assert "VERDICT: FAIL" in proc.stdout and proc.returncode == 1, proc.stdout[-3000:]
