"""Fixtures for the glTF tests: the Khronos validator (node) and an independent reader.

The reader decodes accessors with numpy from what pygltflib parses, evaluates LINEAR
samplers (lerp, slerp) and composes node TRS down the hierarchy itself, so the round trip
does not reuse the exporter's own maths.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib as gl
import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "tools"
SCRIPT = TOOLS / "gltf_validate.mjs"


@pytest.fixture(scope="session")
def validate():
    """``validate(*paths) -> list of reports`` (dicts with errors, warnings, messages).

    Skipped only where node is missing; where node is there and the validator is not
    installed yet, it is installed (``npm ci`` in tools/, as ``make test`` does).
    """
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the Khronos glTF validator needs it")
    if not (TOOLS / "node_modules" / "gltf-validator").is_dir():
        npm = shutil.which("npm")
        assert npm, "node without npm: cannot install the glTF validator"
        subprocess.run([npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"], cwd=TOOLS,
                       check=True, timeout=300)

    def run(*paths: Path) -> list[dict]:
        proc = subprocess.run([node, str(SCRIPT), *map(str, paths)], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode in (0, 1), proc.stderr
        reports = [json.loads(line) for line in proc.stdout.splitlines()]
        assert len(reports) == len(paths)
        return reports

    return run


def _components(type_: str) -> int:
    return {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[type_]


_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
           5126: np.float32}


def _mat_trs(t, r, s) -> np.ndarray:
    x, y, z, w = np.asarray(r, dtype=np.float64) / np.linalg.norm(r)
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m = np.eye(4)
    m[:3, :3] = rot * np.asarray(s, dtype=np.float64)[None, :]
    m[:3, 3] = t
    return m


def _slerp(a, b, u):
    d = float(np.dot(a, b))
    if d > 1 - 1e-12:
        q = a + u * (b - a)
        return q / np.linalg.norm(q)
    th = np.arccos(np.clip(d, -1.0, 1.0))
    return (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)


@dataclass
class GltfFile:
    doc: gl.GLTF2
    blob: bytes

    @classmethod
    def load(cls, path: Path) -> GltfFile:
        doc = gl.GLTF2().load(str(path))
        if str(path).endswith(".glb"):
            blob = doc.binary_blob()
        else:
            blob = (Path(path).parent / doc.buffers[0].uri).read_bytes()
        return cls(doc, blob)

    def accessor(self, index: int) -> np.ndarray:
        acc = self.doc.accessors[index]
        view = self.doc.bufferViews[acc.bufferView]
        assert view.byteStride in (None, 0)
        k = _components(acc.type)
        dtype = np.dtype(_DTYPES[acc.componentType])
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        data = np.frombuffer(self.blob, dtype=dtype, count=acc.count * k, offset=start)
        return data.reshape(acc.count, k)

    def node_index(self, name: str) -> int:
        return next(i for i, n in enumerate(self.doc.nodes) if n.name == name)

    def channels(self) -> list[tuple[int, str, np.ndarray, np.ndarray]]:
        """(node, path, key times (K,), values (K, k)) of the first animation."""
        if not self.doc.animations:
            return []
        anim = self.doc.animations[0]
        out = []
        for ch in anim.channels:
            s = anim.samplers[ch.sampler]
            assert s.interpolation == "LINEAR"
            out.append((ch.target.node, ch.target.path, self.accessor(s.input)[:, 0],
                        self.accessor(s.output)))
        return out

    def weights(self, node: int, times) -> np.ndarray | None:
        """The morph weights of ``node`` at ``times``, (T, K), linearly interpolated
        between keys as glTF's LINEAR weights are; None without a weights channel."""
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        for n, path, kt, kv in self.channels():
            if n == node and path == "weights":
                kt = kt.astype(np.float64)
                kv = kv.astype(np.float64).reshape(kt.size, -1)
                return np.stack([np.interp(times, kt, kv[:, j]) for j in range(kv.shape[1])],
                                axis=-1)
        return None

    def world(self, times) -> np.ndarray:
        """World transforms of every node at ``times``: (nodes, T, 4, 4)."""
        times = np.atleast_1d(np.asarray(times, dtype=np.float64))
        nodes = self.doc.nodes
        trs = []
        for n in nodes:
            trs.append({"translation": np.tile(n.translation or [0, 0, 0], (times.size, 1)),
                        "rotation": np.tile(n.rotation or [0, 0, 0, 1], (times.size, 1)),
                        "scale": np.tile(n.scale or [1, 1, 1], (times.size, 1))})
        for node, path, kt, kv in self.channels():
            if path == "weights":   # morph weights move vertices, not the node
                continue
            kt = kt.astype(np.float64)
            kv = kv.astype(np.float64)
            vals = []
            for t in times:
                tc = min(max(t, kt[0]), kt[-1])
                i = min(max(int(np.searchsorted(kt, tc, side="right")) - 1, 0), len(kt) - 2)
                u = (tc - kt[i]) / (kt[i + 1] - kt[i])
                if path == "rotation":
                    vals.append(_slerp(kv[i], kv[i + 1], u))
                else:
                    vals.append(kv[i] + u * (kv[i + 1] - kv[i]))
            trs[node][path] = np.array(vals)
        local = np.array([[_mat_trs(d["translation"][k], d["rotation"][k], d["scale"][k])
                           for k in range(times.size)] for d in trs])
        world = np.full_like(local, np.nan)

        def visit(i: int, parent: np.ndarray) -> None:
            world[i] = parent @ local[i]
            for c in nodes[i].children or []:
                visit(c, world[i])

        for root in self.doc.scenes[self.doc.scene or 0].nodes:
            visit(root, np.broadcast_to(np.eye(4), local.shape[1:]))
        return world


@pytest.fixture
def read_gltf():
    return GltfFile.load
