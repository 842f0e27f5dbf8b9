// Load a .glb with three.js's GLTFLoader in headless Chromium, play its first clip and save
// a screenshot.  `make check-threejs` (not part of `make test`).
//
//   node tools/threejs_check.mjs SCENE.glb OUT.png [--browser PATH] [--time S]
//
// Serves a page, three.js and the file from 127.0.0.1, starts Chromium with a fresh
// profile and SwiftShader (no GPU needed), and waits for the page to POST its result: the
// node count, the clip's duration and tracks, and the canvas as PNG. Exit 0 when the file
// loaded, the clip has tracks and the image is not blank; 1 otherwise.
import { spawn } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync, writeFileSync, existsSync } from "node:fs";
import http from "node:http";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const args = process.argv.slice(2);
const opt = (name, dflt) => {
  const i = args.indexOf(name);
  if (i < 0) return dflt;
  const v = args[i + 1];
  args.splice(i, 2);
  return v;
};
const browserArg = opt("--browser", null);
const playTime = Number(opt("--time", "1.0"));
const [glbPath, outPng] = args;
if (!glbPath || !outPng) {
  process.stderr.write("usage: node threejs_check.mjs SCENE.glb OUT.png [--browser PATH]\n");
  process.exit(2);
}
const browser = browserArg ?? ["chromium-headless-shell", "chromium", "google-chrome"]
  .map((b) => ["/usr/bin/" + b, "/usr/lib/chromium/" + b]).flat().find((p) => existsSync(p));
if (!browser) {
  process.stderr.write("threejs_check: no Chromium found (apt-get install chromium-headless-shell)\n");
  process.exit(2);
}

const page = `<!doctype html><html><body style="margin:0">
<script type="importmap">{"imports":{"three":"/three/build/three.module.js",
"three/addons/":"/three/examples/jsm/"}}</script>
<script type="module">
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
const report = (r) => fetch("/report", { method: "POST", body: JSON.stringify(r) });
try {
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setSize(640, 480);
  document.body.appendChild(renderer.domElement);
  const gltf = await new GLTFLoader().loadAsync("/scene.glb");
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0.85, 0.9, 0.95);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x445533, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.set(1, 2, 1);
  scene.add(sun, gltf.scene);
  const clip = gltf.animations[0];
  const mixer = new THREE.AnimationMixer(gltf.scene);
  if (clip) mixer.clipAction(clip).play();
  mixer.update(${playTime});
  gltf.scene.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const size = box.getSize(new THREE.Vector3()).length();
  const centre = box.getCenter(new THREE.Vector3());
  const camera = new THREE.PerspectiveCamera(40, 640 / 480, size / 100, size * 10);
  camera.position.copy(centre).add(new THREE.Vector3(0.6, 0.35, 1.0).multiplyScalar(1.5 * size));
  camera.lookAt(centre);
  renderer.render(scene, camera);
  let nodes = 0;
  gltf.scene.traverse(() => nodes++);
  await report({ ok: true, nodes, duration: clip ? clip.duration : 0,
                 tracks: clip ? clip.tracks.length : 0,
                 png: renderer.domElement.toDataURL("image/png") });
} catch (e) {
  await report({ ok: false, error: String(e && e.stack || e) });
}
</script></body></html>`;

const types = { ".js": "text/javascript", ".html": "text/html", ".glb": "model/gltf-binary" };
let child;
const server = http.createServer((req, res) => {
  const url = decodeURIComponent(req.url.split("?")[0]);
  if (req.method === "POST" && url === "/report") {
    let body = "";
    req.on("data", (c) => (body += c));
    req.on("end", () => {
      res.end("ok");
      finish(JSON.parse(body));
    });
    return;
  }
  let file;
  if (url === "/" || url === "/index.html") {
    res.writeHead(200, { "content-type": types[".html"] });
    return res.end(page);
  } else if (url === "/scene.glb") {
    file = path.resolve(glbPath);
  } else if (url.startsWith("/three/") && !url.includes("..")) {
    file = path.join(here, "node_modules", url);
  }
  if (!file || !existsSync(file)) {
    res.writeHead(404);
    return res.end();
  }
  res.writeHead(200, { "content-type": types[path.extname(file)] ?? "application/octet-stream" });
  res.end(readFileSync(file));
});

const profile = mkdtempSync(path.join(os.tmpdir(), "leafwind-chromium-"));
const timer = setTimeout(() => finish({ ok: false, error: "timed out after 60 s" }), 60000);

function finish(r) {
  clearTimeout(timer);
  if (child) child.kill("SIGKILL");
  server.close();
  rmSync(profile, { recursive: true, force: true });
  let blank = true;
  if (r.ok) {
    const png = Buffer.from(r.png.split(",")[1], "base64");
    writeFileSync(outPng, png);
    blank = png.length < 5000;   // a flat background compresses to a few hundred bytes
    delete r.png;
  }
  const ok = r.ok && r.tracks > 0 && !blank;
  process.stdout.write(JSON.stringify({ ...r, screenshot: r.ok ? outPng : null, blank }) + "\n");
  process.exit(ok ? 0 : 1);
}

server.listen(0, "127.0.0.1", () => {
  const { port } = server.address();
  child = spawn(browser, [
    "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", `--user-data-dir=${profile}`, "--remote-debugging-port=0",
    `http://127.0.0.1:${port}/index.html`,
  ], { stdio: ["ignore", "ignore", "pipe"] });
  child.on("exit", (code) => {
    if (server.listening) finish({ ok: false, error: `browser exited with ${code}` });
  });
});
