"""What the web page's tests compare with: the CPU poses as the page's hooks return them,
the scenes, the export, and the checks (shared by the test modules of this folder)."""

from __future__ import annotations

import contextlib
import functools
import http.server
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from leafwind.motion import mat_petiole_straight
from leafwind.render.renderer import scene_bounds
from leafwind.scene import Scene, load_scene

ROOT = Path(__file__).resolve().parents[2]

#: The must-show scenes: the default (a 48-leaf cut branch), a twig, a 200-leaf tree.
SCENES: dict[str, str | None] = {
    "default": None,
    "twig": str(ROOT / "examples" / "twig.toml"),
    "tree200": '[layout]\nkind = "tree"\ncount = 200\n',
}
#: The times of the parity checks, s.
TIMES = (0.0, 1 / 3, 2.0, 7.77)


def scene_file(name: str, folder: Path) -> Path | None:
    """The scene ``name`` of :data:`SCENES` as a file (None: the embedded default)."""
    spec = SCENES.get(name, name)
    if spec is None:
        return None
    if "\n" in spec:
        p = folder / f"{name}.toml"
        p.write_text(spec)
        return p
    return Path(spec)


def load(name: str, folder: Path) -> Scene:
    path = scene_file(name, folder)
    return Scene.default() if path is None else load_scene(path)


def export_cli(scene: Path | None, out: Path, *extra: str) -> Path:
    """``leafwind export [SCENE] -o OUT [EXTRA]`` (the CLI, as a user runs it)."""
    args = [sys.executable, "-m", "leafwind", "export", *([str(scene)] if scene else []),
            "-o", str(out), *extra]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    if r.returncode:
        raise AssertionError(f"{' '.join(args[2:])} failed ({r.returncode}):\n"
                             f"{r.stdout}\n{r.stderr}")
    return out


def export(scene: Scene, out: Path) -> Path:
    """The page of ``scene`` as one ``.html`` file, in this process (what ``leafwind
    export -o OUT.html`` writes, without a second interpreter's start-up)."""
    from leafwind.export.web import save_web

    save_web(out, scene)
    return out


@functools.cache
def web_export_missing() -> str | None:
    """Why this checkout cannot export the web page (None: it can)."""
    import importlib.util

    if importlib.util.find_spec("leafwind.export.web") is None:
        return "no leafwind.export.web (the web page export) in this checkout"
    return None


@functools.cache
def web_cli_missing() -> str | None:
    """Why ``leafwind export --format web`` is not there (None: it is)."""
    r = subprocess.run([sys.executable, "-m", "leafwind", "export", "--help"],
                       capture_output=True, text=True, timeout=120)
    return None if "web" in r.stdout else "leafwind export has no --format web here"


# ----------------------------------------------------------------------- reference
def reference(scene: Scene, t: float) -> dict[str, np.ndarray]:
    """What ``laminaMatrices(t)``, ``petioleMatrices(t)`` and ``branchMatrices(t)`` must
    give, ``(N, 4, 4)`` float64 row-major: the poses file's ``world`` (no leaf scale),
    the petiole's draw matrix (the unit-scale petiole mesh to world, as the native
    renderer builds it) and ``branch_world``."""
    p = scene.poses(np.array([float(t)]), jit=False)  # the numpy reference: no compile
    s = np.asarray(scene.leaf_scale, dtype=np.float64) * np.ones(scene.n_leaves)
    sm = np.zeros((len(s), 4, 4))
    sm[:, 0, 0] = sm[:, 1, 1] = sm[:, 2, 2] = s
    sm[:, 3, 3] = 1.0
    local = p.local[:, 0].copy()
    local[:, :3, 3] /= s[:, None]
    pet = p.base[:, 0] @ mat_petiole_straight(local, scene.leaf_spec.petiole_length) @ sm
    return {"lamina": p.world[:, 0], "petiole": pet, "branch": p.branch[:, 0],
            "scale": s}


def from_page(flat: np.ndarray, n: int) -> np.ndarray:
    """16·n column-major floats → ``(n, 4, 4)`` row-major (column-vector matrices)."""
    assert flat.shape == (16 * n,), (flat.shape, n)
    return flat.reshape(n, 4, 4).transpose(0, 2, 1).astype(np.float64)


def size_of(scene: Scene) -> float:
    """The scene's size: its rest bounds' diagonal, m."""
    lo, hi = scene_bounds(scene)
    return float(np.linalg.norm(hi - lo))


def parity_error(got: np.ndarray, ref: np.ndarray, size: float,
                 scale: np.ndarray | float = 1.0) -> float:
    """The worst error, relative: translations over ``size``, the 3x3 parts over the
    matrices' own ``scale`` (1 for rotations); the bottom row must be (0, 0, 0, 1)."""
    assert got.shape == ref.shape, (got.shape, ref.shape)
    if not np.isfinite(got).all():
        return float("inf")
    sc = np.broadcast_to(np.asarray(scale, dtype=np.float64), got.shape[:1])
    lin = np.abs(got[:, :3, :3] - ref[:, :3, :3]).max(axis=(1, 2)) / sc
    tr = np.abs(got[:, :3, 3] - ref[:, :3, 3]).max(axis=1) / size
    row = np.abs(got[:, 3] - ref[:, 3]).max(axis=1)
    return float(max(lin.max(initial=0), tr.max(initial=0), row.max(initial=0)))


def page_matrices(b, scene: Scene, t: float) -> dict[str, np.ndarray]:
    """The page's three arrays at ``t`` as ``(N, 4, 4)``."""
    nl, nb = scene.n_leaves, len(scene.rig.branches)
    return {"lamina": from_page(b.float32(f"leafwind.laminaMatrices({t!r})"), nl),
            "petiole": from_page(b.float32(f"leafwind.petioleMatrices({t!r})"), nl),
            "branch": from_page(b.float32(f"leafwind.branchMatrices({t!r})"), nb)}


def check_parity(b, scene: Scene, times=TIMES, tol: float = 1e-4) -> dict[str, float]:
    """Each array's worst relative error over ``times``; raises AssertionError past
    ``tol``, naming the array, the time and the worst leaf or branch."""
    size = size_of(scene)
    worst = {"lamina": 0.0, "petiole": 0.0, "branch": 0.0}
    for t in times:
        ref = reference(scene, t)
        got = page_matrices(b, scene, t)
        for key in worst:
            scale = ref["scale"] if key == "petiole" else 1.0
            err = parity_error(got[key], ref[key], size, scale)
            if err > tol:
                i = int(np.argmax(np.abs(got[key] - ref[key]).reshape(len(ref[key]), -1)
                                  .max(axis=1)))
                raise AssertionError(
                    f"{key}Matrices({t}) off by {err:.3g} (relative) > {tol:g}; worst "
                    f"#{i}:\npage\n{got[key][i]}\nleafwind poses\n{ref[key][i]}")
            worst[key] = max(worst[key], err)
    return worst


# ----------------------------------------------------------------------- images
def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks."""
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0


def canvas_mask(b, expression: str) -> tuple[np.ndarray, float]:
    """The canvas after ``expression`` as a mask (pixels > 127 grey) and the share of
    pixels that are neither pure black nor pure white."""
    rgba = b.canvas_after(expression)
    rgb = rgba[..., :3].astype(int)
    pure = ((rgb == 0).all(-1)) | ((rgb == 255).all(-1))
    return rgb.mean(-1) > 127, float(1.0 - pure.mean())


def write_masks(path: Path, page: np.ndarray, native: np.ndarray) -> None:
    """Page mask | native mask | difference (white both, red page only, blue native
    only) side by side, as a PNG to look at."""
    from PIL import Image

    h, w = page.shape
    diff = np.zeros((h, w, 3), np.uint8)
    diff[page & native] = 255
    diff[page & ~native] = (255, 0, 0)
    diff[native & ~page] = (0, 80, 255)
    grey = [np.repeat((m[..., None] * 255).astype(np.uint8), 3, -1) for m in (page, native)]
    Image.fromarray(np.concatenate([*grey, diff], axis=1)).save(path)


@contextlib.contextmanager
def serve(folder: Path) -> Iterator[str]:
    """A static server of ``folder`` on 127.0.0.1 for the page's folder export (ES
    modules do not load from file:// in a browser without flags); yields its base URL."""
    handler = functools.partial(_QuietHandler, directory=str(folder))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    th = threading.Thread(target=httpd.serve_forever, daemon=True)
    th.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()
        th.join(timeout=5)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args: object) -> None:  # no request lines in the test output
        pass
