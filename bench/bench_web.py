"""The web page against the baked glb: file size, load time, per-frame JavaScript time.

For canopies of 1k, 10k and 100k leaves (``[layout] kind = "canopy"``), in headless
Chromium (SwiftShader's WebGL2 on this machine's CPU cores; no GPU):

- ``page``: ``leafwind export SCENE -o page.html`` (one self-contained file, the wind
  live and without end): its size, and the time from navigation start to
  ``leafwind.ready`` (the scene on the GPU and its first frame submitted; neither load
  waits for SwiftShader to finish rasterising it), best of the repeats;
- ``glb``: the same scene baked for 10 s at 30 fps (``gltf_bytes``, as ``leafwind export
  -o scene.glb`` writes it): its size, and the time from navigation start to three.js's
  ``GLTFLoader`` having parsed it and the first frame submitted, in the same browser, served
  by the same local static server as the page (three.js 0.187.0 from tools/node_modules).
  Past 10k leaves (1k with ``--quick``) the 10 s glb is too big to bake here (2 GB at
  100k): its size is extrapolated from 0.1 s and 0.2 s bakes (4 and 7 keys: the bytes per
  key and the rest). Its load is timed up to ``LEAFWIND_BENCH_WEB_GLB_LOAD`` leaves
  (default 1000: three.js takes minutes over the 10k-leaf glb's 10,000 animated nodes
  under SwiftShader; set 10000 to time it);
- ``frame``: the page's own JavaScript time per animation frame (``leafwind.profile``:
  from the rAF callback's start to ``renderer.render``'s return) at each size, as a
  ratio to the 1k-leaf page's (the target is <= 1.2: nothing per leaf on the CPU).

Page and glb loads alternate (interleaved), so the ratio page/glb shares the machine's
noise; a fresh browser for each size.
"""

from __future__ import annotations

import functools
import http.server
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "tools" / "node_modules" / "three"
VIEW = (640, 360)
#: Animation frames ``leafwind.profile`` averages (SwiftShader draws 100k leaves in seconds).
FRAMES = 10

_GLB_PAGE = """<!doctype html><html><body style="margin:0">
<script type="importmap">{"imports":{"three":"./three/build/three.module.js",
"three/addons/":"./three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
window.done = (async () => {
  const renderer = new THREE.WebGLRenderer({ antialias: true });
  renderer.setSize(innerWidth, innerHeight);
  document.body.appendChild(renderer.domElement);
  const gltf = await new GLTFLoader().loadAsync(new URLSearchParams(location.search).get("f"));
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x445533, 2.0), gltf.scene);
  scene.background = new THREE.Color(0.85, 0.9, 0.95);
  gltf.scene.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const cam = new THREE.PerspectiveCamera(40, innerWidth / innerHeight, 0.01, 1000);
  const c = box.getCenter(new THREE.Vector3()), r = box.getSize(new THREE.Vector3()).length();
  cam.position.set(c.x, c.y, c.z + 1.5 * r); cam.lookAt(c);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  if (gltf.animations[0]) mixer.clipAction(gltf.animations[0]).play();
  mixer.update(0);
  renderer.render(scene, cam);  // submitted, as the page's ready: raster time excluded
  return { ms: performance.now(), tracks: gltf.animations[0]?.tracks.length ?? 0 };
})();
</script></body></html>"""


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args: object) -> None:
        pass


def _serve(folder: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    httpd = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_Quiet, directory=str(folder)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, f"http://127.0.0.1:{httpd.server_address[1]}/"


def _scene_toml(n: int, duration: float) -> str:
    return f'duration = {duration}\nfps = 30.0\n\n[layout]\nkind = "canopy"\ncount = {n}\n'


def _export_page(toml: Path, out: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "leafwind", "export", str(toml), "-o", str(out)],
                       capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"leafwind export failed: {r.stderr.strip() or r.stdout.strip()}")


def _glb(n: int, duration: float) -> bytes:
    from leafwind.export.gltf import gltf_bytes
    from leafwind.scene import Scene
    from leafwind.scene.config import parse_scene_config

    sc = Scene(parse_scene_config({"duration": duration, "fps": 30.0,
                                   "layout": {"kind": "canopy", "count": n}}))
    return gltf_bytes(sc)["scene.glb"]


def _load_page(b, url: str) -> float:
    """Navigation start to ``leafwind.ready``, ms (the page's own clock)."""
    b.open(url, size=VIEW, timeout=600)
    return float(b.evaluate("leafwind.ready.then(() => performance.now())", timeout=600))


def _load_glb(b, url: str) -> float:
    b.open(url, size=VIEW, timeout=600)
    r = b.evaluate("window.done", timeout=600)
    if not r["tracks"]:
        raise RuntimeError("the glb loaded without an animation")
    return float(r["ms"])


def _log(msg: str) -> None:
    print(f"  bench_web: {msg}", file=sys.stderr, flush=True)


def run(quick: bool = False) -> list[dict]:
    from leafwind._chromium import Chromium, find_browser

    if find_browser() is None:
        return [{"bench": "web", "case": "skipped: no Chromium (make chromium)"}]
    if not (THREE / "build" / "three.module.js").is_file():
        return [{"bench": "web", "case": "skipped: no three.js (make tools/node_modules/"
                 ".installed)"}]
    sizes = [1_000, 10_000] if quick else [1_000, 10_000, 100_000]
    bake_max = 1_000 if quick else 10_000  # leaves of a 10 s glb baked here
    load_max = int(os.environ.get("LEAFWIND_BENCH_WEB_GLB_LOAD", "1000"))
    repeats = 1 if quick else 2
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="leafwind-bench-web-") as tmp:
        folder = Path(tmp)
        (folder / "three").symlink_to(THREE)
        (folder / "glb.html").write_text(_GLB_PAGE)
        httpd, base = _serve(folder)
        try:
            # One browser a size: the GPU process of SwiftShader keeps rasterising the
            # frames queued at 100k leaves long after their JavaScript returned.
            frame0 = None
            for n in sizes:
                t0 = time.perf_counter()
                toml = folder / f"canopy{n}.toml"
                toml.write_text(_scene_toml(n, 10.0))
                page = folder / f"canopy{n}.html"
                _export_page(toml, page)
                baked = n <= bake_max
                if baked:
                    glb = _glb(n, 10.0)
                    (folder / f"canopy{n}.glb").write_bytes(glb)
                    glb_mb = len(glb) / 1e6
                else:  # the keys' bytes scale with their count: two short bakes
                    k1, k2 = (len(_glb(n, d)) for d in (0.1, 0.2))  # 4 and 7 keys
                    glb_mb = (k1 + (k2 - k1) / 3 * (301 - 4)) / 1e6
                _log(f"{n} leaves exported and baked ({time.perf_counter() - t0:.0f} s)")
                timed = baked and n <= load_max
                page_ms = glb_ms = float("inf")
                with Chromium(timeout=900) as b:
                    for i in range(repeats if n < 10_000 else 1):
                        if i:  # the profile below runs on the last load
                            page_ms = min(page_ms, _load_page(b, base + page.name))
                        if timed:
                            glb_ms = min(glb_ms, _load_glb(b, f"{base}glb.html?f=canopy{n}.glb"))
                    page_ms = min(page_ms, _load_page(b, base + page.name))
                    b.evaluate("leafwind.profile(3)", timeout=900)  # past the first frames
                    prof = b.evaluate(f"leafwind.profile({FRAMES})", timeout=900)
                _log(f"{n} leaves loaded and profiled ({time.perf_counter() - t0:.0f} s)")
                frame0 = frame0 or prof["jsMs"]
                page_mb = page.stat().st_size / 1e6
                rows.append({
                    "bench": "web", "case": "page_vs_glb", "leaves": n,
                    "page_MB": page_mb, "glb_MB": glb_mb, "x_size": page_mb / glb_mb,
                    "page_load_s": page_ms / 1e3,
                    "glb_load_s": glb_ms / 1e3 if timed else None,
                    "x_load": page_ms / glb_ms if timed else None,
                    "frame_js_ms": prof["jsMs"], "x_frame_1k": prof["jsMs"] / frame0,
                    "glb": "baked" if baked else "size from 0.1 + 0.2 s bakes",
                })
        finally:
            httpd.shutdown()
            httpd.server_close()
    return rows
