// leafwind's wind on a three.js scene: the motion of `leafwind export --format web`,
// evaluated on the GPU every frame, for ever (docs/web.md).
//
//   import * as THREE from "three";
//   import { loadScene, LeafwindWind } from "./leafwind-wind.js";
//   const data = await loadScene("leafwind-scene.json");        // + leafwind-scene.bin
//   const wind = new LeafwindWind(renderer, data);
//   scene.add(wind.object);                                       // leaves and bark
//   renderer.setAnimationLoop((ms) => { wind.update(ms / 1000); renderer.render(scene, camera); });
//   wind.setWind({ preset: "fresh-breeze" });                     // live, cross-faded
//
// The pose pass is leafwind's own GLSL (render/glsl/*.glsl, GLSL ES 3.00 preamble), run by
// transform feedback on three.js's WebGL2 context: a pass for the structural branches
// (each walks its parent chain), one for the leaf-bearing twigs, one for the leaves. Their
// matrices go to float textures (a PIXEL_UNPACK_BUFFER copy on the GPU) that the instanced
// draws read by gl_InstanceID: nothing per leaf or branch on the CPU per frame.
import * as THREE from "three";

export const FORMAT = "leafwind-web";
export const FORMAT_VERSION = 1;

const REFERENCE_SPEED = 4.5;
const FADE_SECONDS = 1.0;
// u_time stays below this (s): float32 keeps it to 4e-6 s (reducedTime).
const EPOCH_SECONDS = 32;

// motion/wind.py and motion/flutter.py: how the wind scales the motion (docs/web.md).
export const windFormulas = {
  /** f(v): the amplitude factor, 1 at the gentle breeze. */
  strength: (v) => Math.tanh(v / 6) / Math.tanh(REFERENCE_SPEED / 6),
  /** The channels' period factor, clip(sqrt(4.5 / v), 0.5, 3). */
  periodFactor: (v) => Math.min(3, Math.max(0.5, Math.sqrt(REFERENCE_SPEED / Math.max(v, 1e-6)))),
  /** The gust channel's period over its table's: max(32, 32 pf(v)). */
  gustPeriod: (v) => Math.max(32, 32 * windFormulas.periodFactor(v)),
  /** flutter_factor(v): o(v) (v / 4.5)^0.25 / o(4.5), o(u) = 1 - exp(-(u / 1.5)^2). */
  flutter: (v) => {
    const o = (u) => 1 - Math.exp(-((u / 1.5) ** 2));
    return (o(v) * (v / REFERENCE_SPEED) ** 0.25) / o(REFERENCE_SPEED);
  },
  /** reconfiguration(v): x / (1 + x), x = (v / 10)^2. */
  reconfiguration: (v) => { const x = (v / 10) ** 2; return x / (1 + x); },
};

const ratio = (a, b) => (Math.abs(b) > 1e-9 ? a / b : 1);

function decodeBase64(text) {
  const bin = atob(text);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out.buffer;
}

function loadImage(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error("leafwind: a leaf texture did not decode"));
    img.src = url;
  });
}

/**
 * The exported scene: `source` is the URL of `leafwind-scene.json` (its `.bin` beside it),
 * or `{header, binary}` (a header object or its JSON text; an ArrayBuffer or base64 text).
 * Resolves to `{header, arrays, images}`: the arrays as typed arrays by name.
 */
export async function loadScene(source) {
  let header, buffer;
  if (typeof source === "string") {
    const res = await fetch(source);
    if (!res.ok) throw new Error(`leafwind: cannot load ${source}: ${res.status}`);
    header = await res.json();
    const bin = await fetch(new URL(source.replace(/\.json$/, ".bin"), document.baseURI));
    if (!bin.ok) throw new Error(`leafwind: cannot load the scene's .bin: ${bin.status}`);
    buffer = await bin.arrayBuffer();
  } else {
    header = typeof source.header === "string" ? JSON.parse(source.header) : source.header;
    buffer = typeof source.binary === "string" ? decodeBase64(source.binary) : source.binary;
  }
  if (header.format !== FORMAT || header.version !== FORMAT_VERSION) {
    throw new Error(`leafwind: not a ${FORMAT} v${FORMAT_VERSION} scene`);
  }
  const types = { float32: Float32Array, int32: Int32Array, uint32: Uint32Array };
  const arrays = {};
  for (const [name, a] of Object.entries(header.arrays)) {
    arrays[name] = new types[a.dtype](buffer, a.offset, a.length / 4);
  }
  const images = { upper: await loadImage(header.textures.upper), lower: null };
  if (header.textures.lower) images.lower = await loadImage(header.textures.lower);
  return { header, arrays, images };
}

// ------------------------------------------------------------------ raw WebGL2 helpers
function compile(gl, type, src, what) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
    throw new Error(`leafwind: ${what} did not compile: ${gl.getShaderInfoLog(s)}`);
  }
  return s;
}

function poseProgram(gl, vert, frag, varyings, what) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, vert, what));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, frag, what));
  gl.transformFeedbackVaryings(p, varyings, gl.INTERLEAVED_ATTRIBS);
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) {
    throw new Error(`leafwind: ${what} did not link: ${gl.getProgramInfoLog(p)}`);
  }
  const uniforms = {};
  const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const u = gl.getActiveUniform(p, i);
    uniforms[u.name] = gl.getUniformLocation(p, u.name);
  }
  return { program: p, uniforms };
}

// three.js leaves its pixel-store state set (e.g. UNPACK_FLIP_Y_WEBGL for images); float
// tables and buffer copies need it plain (a flip is an INVALID_OPERATION from a buffer).
function plainUnpack(gl) {
  gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
  gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 4);
  gl.pixelStorei(gl.UNPACK_ROW_LENGTH, 0);
  gl.pixelStorei(gl.UNPACK_IMAGE_HEIGHT, 0);
  gl.pixelStorei(gl.UNPACK_SKIP_ROWS, 0);
  gl.pixelStorei(gl.UNPACK_SKIP_PIXELS, 0);
}

function floatTexture(gl, w, h, format, data) {
  plainUnpack(gl);
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, tex);
  const internal = { RGBA: gl.RGBA32F, RG: gl.RG32F }[format];
  gl.texImage2D(gl.TEXTURE_2D, 0, internal, w, h, 0, gl[format], gl.FLOAT, data ?? null);
  for (const [k, v] of [[gl.TEXTURE_MIN_FILTER, gl.NEAREST], [gl.TEXTURE_MAG_FILTER, gl.NEAREST],
    [gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE], [gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE]]) {
    gl.texParameteri(gl.TEXTURE_2D, k, v);
  }
  return tex;
}

// Rows of `per` records of `texels` RGBA texels each: the layout of every pose texture,
// within the GPU's MAX_TEXTURE_SIZE (WebGL2 guarantees 2048).
function grid(count, texels, maxSide) {
  const per = Math.max(1, Math.floor(maxSide / texels));
  const rows = Math.max(1, Math.ceil(count / per));
  if (rows > maxSide) throw new Error(`leafwind: ${count} records exceed the GPU's textures`);
  return { per, rows, width: per * texels, height: rows, texels: per * texels * rows };
}

/** leafwind's wind on the GPU, drawn as three.js instanced meshes (`object`). */
export class LeafwindWind {
  /**
   * @param {THREE.WebGLRenderer} renderer  a WebGL2 renderer
   * @param {{header, arrays, images}} data  from loadScene
   */
  constructor(renderer, data) {
    const gl = renderer.getContext();
    if (!(typeof WebGL2RenderingContext !== "undefined" && gl instanceof WebGL2RenderingContext)) {
      throw new Error("leafwind: needs WebGL2");
    }
    if (!gl.getExtension("EXT_color_buffer_float")) {
      throw new Error("leafwind: needs the WebGL2 extension EXT_color_buffer_float");
    }
    this.renderer = renderer;
    this.gl = gl;
    this.header = data.header;
    this.arrays = data.arrays;
    const h = this.header;
    this.maxTextureSize = gl.getParameter(gl.MAX_TEXTURE_SIZE);
    this.time = 0;
    this._wantsPose = true;
    this._silhouette = false;
    this._setupPasses();
    this._setupWind();
    this._setupDraws(data.images);
    this.info = {
      leaves: h.leaves, branches: h.branches, loop: h.loop, duration: h.duration, fps: h.fps,
      size: h.size.slice(), three: THREE.REVISION, maxTextureSize: this.maxTextureSize,
      wind: { preset: h.wind.preset, speed: h.wind.speed, direction: this.wind.direction },
      presets: this.presets(), fadeSeconds: FADE_SECONDS,
    };
  }

  // ------------------------------------------------------------ the pose passes
  _setupPasses() {
    const gl = this.gl;
    const h = this.header;
    const A = this.arrays;
    const side = this.maxTextureSize;
    const frag = h.glsl.pose_frag;
    const mats = ["tf_c0", "tf_c1", "tf_c2", "tf_c3"];
    const leafOut = [...mats, "tf_p0", "tf_p1", "tf_p2", "tf_p3", ...(h.flutter ? ["tf_bend"] : [])];
    this._progs = {
      struct: poseProgram(gl, h.glsl.pose_struct, frag, mats, "the structural pose pass"),
      twig: poseProgram(gl, h.glsl.pose_twig, frag, mats, "the twig pose pass"),
      leaf: poseProgram(gl, h.glsl.pose_leaf, frag, leafOut, "the leaf pose pass"),
    };
    const nS = h.structural, nT = h.twigs, nL = h.leaves;
    // Outputs: struct (4 texels a branch), twig (4), leaf (8 or 9: lamina, petiole, bend).
    this._grids = {
      struct: grid(Math.max(nS, 1), 4, side), twig: grid(Math.max(nT, 1), 4, side),
      leaf: grid(Math.max(nL, 1), h.leaf_stride, side),
      rec: grid(Math.max(nS, 1), 8, side),
    };
    this._out = {};
    this._tex = {};
    for (const k of ["struct", "twig", "leaf"]) {
      const g = this._grids[k];
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, g.texels * 16, gl.DYNAMIC_COPY);
      this._out[k] = buf;
      this._tex[k] = floatTexture(gl, g.width, g.height, "RGBA", null);
    }
    if (nS === 0) {  // the twig pass reads identity parents: a complete texture all the same
      const eye = new Float32Array(this._grids.struct.texels * 4);
      for (let i = 0; i < eye.length; i += 16) eye[i] = eye[i + 5] = eye[i + 10] = eye[i + 15] = 1;
      gl.bindBuffer(gl.ARRAY_BUFFER, this._out.struct);
      gl.bufferSubData(gl.ARRAY_BUFFER, 0, eye);
      this._copyToTexture("struct");
    }
    const rg = this._grids.rec;
    const rec = new Float32Array(rg.texels * 4);
    rec.set(A.struct_records);
    this._tex.rec = floatTexture(gl, rg.width, rg.height, "RGBA", rec);
    // Vertex inputs: the records of leafwind.motion.PackedRig, as they are.
    const vbo = (arr) => {
      const b = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, b);
      gl.bufferData(gl.ARRAY_BUFFER, arr, gl.STATIC_DRAW);
      return b;
    };
    const vao = (prog, layout) => {
      const v = gl.createVertexArray();
      gl.bindVertexArray(v);
      for (const [buf, stride, attrs] of layout) {
        gl.bindBuffer(gl.ARRAY_BUFFER, buf);
        for (const [name, size, offset] of attrs) {
          const loc = gl.getAttribLocation(prog.program, name);
          if (loc < 0) continue;
          gl.enableVertexAttribArray(loc);
          gl.vertexAttribPointer(loc, size, gl.FLOAT, false, stride, offset);
        }
      }
      gl.bindVertexArray(null);
      return v;
    };
    const rows4 = (names, from) => names.map((n, i) => [n, 4, (from + 4 * i) * 4]);
    const leafAttrs = [...rows4(["i_att0", "i_att1", "i_att2", "i_amp", "i_disp", "i_chan", "i_off"], 0),
      ["i_gust", 2, 28 * 4], ...(h.flutter ? rows4(["i_fchan", "i_foff", "i_famp"], 30) : [])];
    this._vaos = {
      struct: vao(this._progs.struct, []),
      twig: nT ? vao(this._progs.twig, [
        [vbo(A.twig_records), 26 * 4, [...rows4(["i_tr0", "i_tr1", "i_tr2", "i_tw", "i_toff", "i_size"], 0),
          ["i_gust", 2, 24 * 4]]],
        [vbo(A.twig_stem), 16, [["i_stem", 4, 0]]], [vbo(A.twig_spos), 16, [["i_spos", 4, 0]]]]) : null,
      leaf: nL ? vao(this._progs.leaf, [[vbo(A.leaf_records), h.leaf_record * 4, leafAttrs],
        [vbo(A.leaf_pos), 16, [["i_lpos", 4, 0]]]]) : null,
    };
    this._tf = gl.createTransformFeedback();
  }

  _copyToTexture(k) {
    const gl = this.gl;
    const g = this._grids[k];
    plainUnpack(gl);
    gl.bindBuffer(gl.PIXEL_UNPACK_BUFFER, this._out[k]);
    gl.bindTexture(gl.TEXTURE_2D, this._tex[k]);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, g.width, g.height, gl.RGBA, gl.FLOAT, 0);
    gl.bindBuffer(gl.PIXEL_UNPACK_BUFFER, null);
  }

  // ------------------------------------------------------------ the wind
  _setupWind() {
    const h = this.header;
    const exported = { name: h.wind.preset, speed: h.wind.speed, gustiness: h.wind.gustiness,
      turbulence: h.wind.turbulence, noise: "noise_exported", chan: "chan_exported",
      cycle: "cycle_exported",
      leaf_mix: h.wind.leaf_mix, twig_mix: h.wind.twig_mix, exported: true };
    this.tables = [exported, ...h.presets];
    this._noiseTex = new Map();  // a table's noise texture, made once
    const d = h.wind.direction;
    this._wind0 = { speed: h.wind.speed, angle: Math.atan2(d[2], d[0]) };
    this.wind = { preset: h.wind.preset, speed: h.wind.speed,
      direction: Math.atan2(d[2], d[0]) * 180 / Math.PI, table: exported };
    this._cur = this._windState(exported, this._wind0.speed, this._wind0.angle);
    this._prev = null;
    this._fade = 0;
    this._fadeStart = null;
    this._listeners = [];
  }

  _noiseTexture(table) {
    if (!this._noiseTex.has(table.noise)) {
      const a = this.header.arrays[table.noise];
      this._noiseTex.set(table.noise, floatTexture(this.gl, a.shape[1], a.shape[0], "RG",
        this.arrays[table.noise]));
    }
    return this._noiseTex.get(table.noise);
  }

  // Everything the pose pass reads for one wind: textures, mixes and the LIVE uniforms.
  _windState(table, speed, angle) {
    const h = this.header;
    const F = windFormulas;
    const base = this.arrays[table.chan];
    const pf = ratio(F.periodFactor(speed), F.periodFactor(table.speed));
    const gust = ratio(F.gustPeriod(speed), F.gustPeriod(table.speed));
    const cyc = this.arrays[table.cycle];  // float64 cycles as (hi, lo) float32 pairs
    const chan = new Float32Array(base);
    const cycles = new Float64Array(chan.length / 4);
    let same = true;
    for (let c = 0; c < chan.length / 4; c++) {
      const kind = base[4 * c + 3];  // 0 flutter (wind-free), 1 leaf / branch / sync, 2 gust
      const k = kind === 2 ? gust : kind === 1 ? pf : 1;
      chan[4 * c + 1] = base[4 * c + 1] * k;
      cycles[c] = (cyc[2 * c] + cyc[2 * c + 1]) * k;
      if (k !== 1) same = false;
    }
    const nc = chan.length / 4;
    const chanTex = floatTexture(this.gl, nc, 1, "RGBA", chan);
    const v0 = this._wind0.speed;
    const v = Math.max(speed, 0);
    const dir = [Math.cos(angle), 0, Math.sin(angle)];
    const dir0 = [Math.cos(this._wind0.angle), 0, Math.sin(this._wind0.angle)];
    const vd = Math.max(v, 0.05);
    // The table's channels divide the scene's loop (the presets are built with it); once
    // rescaled (flutter channels are not) they need not: then the epochs alone reduce t.
    const loop = same ? h.loop : null;
    return {
      table, speed: v, angle, noise: this._noiseTexture(table), chan: chanTex, loop,
      chanData: chan, cycles, epoch: 0,
      leafMix: table.leaf_mix, twigMix: table.twig_mix,
      liveLeaf: [ratio(F.strength(v), F.strength(v0)), ratio(F.strength(v), F.strength(v0)),
        Math.PI / 2, ratio(F.flutter(v), F.flutter(v0))],
      liveCurl: ratio(F.reconfiguration(v), F.reconfiguration(v0)),
      liveBranch: [ratio(F.strength(v), F.strength(v0)), v, v0, v0 > 0 ? v0 / vd : 1],
      liveDir: v0 > 0 || v > 0 ? [(dir[0] - dir0[0]) / vd, 0, (dir[2] - dir0[2]) / vd] : [0, 0, 0],
    };
  }

  /**
   * Change the wind live, as the viewer does: `preset` (a name of `presets()`), `speed`
   * (m/s), `direction` (degrees about +Y from +X, towards +Z), any subset. The motion
   * cross-fades to the new wind over a second, without a jump.
   */
  setWind({ preset, speed, direction } = {}) {
    const w = this.wind;
    let table = w.table;
    if (preset !== undefined && preset !== null) {  // a preset again: its own speed again
      // The exported wind's own preset name gives back the exported wind itself, exactly.
      const t = this.tables.find((x) => x.name === preset && x.exported) ??
        this.tables.find((x) => x.name === preset);
      if (!t) throw new Error(`leafwind: no wind preset ${JSON.stringify(preset)}`);
      table = t;
      w.preset = preset;
      if (speed === undefined) speed = t.speed;
    }
    if (speed !== undefined) {
      if (!(Number.isFinite(speed) && speed >= 0 && speed <= 100)) {
        throw new Error(`leafwind: speed must be in [0, 100] m/s, got ${speed}`);
      }
      w.speed = speed;
    }
    if (direction !== undefined) {
      if (!Number.isFinite(direction)) throw new Error(`leafwind: direction must be a number, got ${direction}`);
      w.direction = direction;
    }
    w.table = table;
    const next = this._windState(table, w.speed, w.direction * Math.PI / 180);
    if (this._prev) this.gl.deleteTexture(this._prev.chan);
    this._prev = this._cur;
    this._cur = next;
    this._fade = 1;
    this._fadeStart = null;
    this._wantsPose = true;
    for (const f of this._listeners) f(this.wind);
  }

  /** Whether a wind change is still cross-fading (each frame then changes the poses). */
  get fading() { return this._fade > 0; }

  /** Whether the pose buffers hold scene time `t` for the current wind (a fade over). */
  posedAt(t) { return !this._wantsPose && this._fade === 0 && this.time === t; }

  /** Wind preset names the page can switch to (each with its own noise tables). */
  presets() { return [...new Set([this.header.wind.preset, ...this.header.presets.map((p) => p.name)])]; }

  /** Call `f(wind)` after every setWind (the page's controls follow it). */
  onWind(f) { this._listeners.push(f); }

  /**
   * Scene time for the shader's float32 `u_time`, reduced in float64: modulo the loop
   * where the motion loops, then by an epoch of EPOCH_SECONDS whose part of every
   * channel's cycle goes into that channel's phase (the chan texture, rewritten once an
   * epoch), so `u_time` stays under EPOCH_SECONDS however long the page plays.
   */
  reducedTime(t) {
    const loop = this._cur.loop;
    if (loop && this._fade === 0) t = ((t % loop) + loop) % loop;
    const epoch = Math.floor(t / EPOCH_SECONDS) * EPOCH_SECONDS;
    for (const st of [this._cur, this._prev]) if (st) this._setEpoch(st, epoch);
    return t - epoch;
  }

  _setEpoch(st, epoch) {
    if (st.epoch === epoch) return;
    const base = st.chanData;
    const chan = new Float32Array(base);
    for (let c = 0; c < chan.length / 4; c++) {
      const cycle = st.cycles[c];
      chan[4 * c + 2] = base[4 * c + 2] + (((epoch % cycle) + cycle) % cycle);
    }
    const gl = this.gl;
    plainUnpack(gl);
    gl.bindTexture(gl.TEXTURE_2D, st.chan);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, chan.length / 4, 1, gl.RGBA, gl.FLOAT, chan);
    gl.bindTexture(gl.TEXTURE_2D, null);
    st.epoch = epoch;
  }

  _setUniforms(p, t) {
    const gl = this.gl;
    const u = p.uniforms;
    const c = this._cur;
    const pv = this._prev && this._fade > 0 ? this._prev : null;
    const w = pv ? this._fade : 0;
    const lerp = (a, b) => (pv ? a.map((x, i) => x * (1 - w) + b[i] * w) : a);
    const set = (name, fn, ...v) => { if (u[name]) gl[fn](u[name], ...v); };
    set("u_time", "uniform1f", t);
    const names = ["common", "cw", "gust", "gw", "gk"];
    for (let r = 0; r < 5; r++) {
      const lm = lerp(c.leafMix[r], pv ? pv.leafMix[r] : null);
      const tm = lerp(c.twigMix[r], pv ? pv.twigMix[r] : null);
      set(`u_leaf_${names[r]}`, "uniform3f", lm[0], lm[1], lm[2]);
      set(`u_twig_${names[r]}`, "uniform2f", tm[0], tm[1]);
    }
    set("u_prev_weight", "uniform1f", w);
    set("u_flutter_lag", "uniform1f", this.header.flutter_lag);
    set("u_flutter_step", "uniform1f", this.header.flutter_step);
    set("u_live_leaf", "uniform4fv", lerp(c.liveLeaf, pv ? pv.liveLeaf : null));
    set("u_live_curl", "uniform1f", lerp([c.liveCurl], pv ? [pv.liveCurl] : null)[0]);
    set("u_live_branch", "uniform4fv", lerp(c.liveBranch, pv ? pv.liveBranch : null));
    set("u_live_dir", "uniform3fv", lerp(c.liveDir, pv ? pv.liveDir : null));
    set("u_twigs_per_row", "uniform1i", this._grids.twig.per);
    // Texture units 0-6 (three.js's state is reset after the passes).
    const units = [["u_noise", c.noise], ["u_chan", c.chan],
      ["u_noise_prev", pv ? pv.noise : c.noise], ["u_chan_prev", pv ? pv.chan : c.chan],
      ["u_struct_rec", this._tex.rec], ["u_struct", this._tex.struct], ["u_twig_tex", this._tex.twig]];
    units.forEach(([name, tex], i) => {
      gl.activeTexture(gl.TEXTURE0 + i);
      gl.bindTexture(gl.TEXTURE_2D, tex);
      set(name, "uniform1i", i);
    });
  }

  _run(k, count) {
    const gl = this.gl;
    const p = this._progs[k];
    gl.useProgram(p.program);
    this._setUniforms(p, this._t32);
    gl.bindVertexArray(this._vaos[k]);
    gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, this._tf);
    gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, this._out[k]);
    gl.beginTransformFeedback(gl.POINTS);
    gl.drawArrays(gl.POINTS, 0, count);
    gl.endTransformFeedback();
    gl.bindBufferBase(gl.TRANSFORM_FEEDBACK_BUFFER, 0, null);
    gl.bindTransformFeedback(gl.TRANSFORM_FEEDBACK, null);
    gl.bindVertexArray(null);
    // Unbind the units before the copy: a texture bound for reading while it is written.
    for (let i = 0; i < 7; i++) { gl.activeTexture(gl.TEXTURE0 + i); gl.bindTexture(gl.TEXTURE_2D, null); }
    this._copyToTexture(k);
  }

  /**
   * Pose everything at scene time `t` (seconds, float64): the passes run on the GPU; call
   * before `renderer.render`. `now` (ms, optional) advances a running cross-fade.
   */
  update(t, now = performance.now()) {
    const gl = this.gl;
    const h = this.header;
    if (this._fade > 0) {
      if (this._fadeStart === null) this._fadeStart = now;
      this._fade = Math.max(0, 1 - (now - this._fadeStart) / (FADE_SECONDS * 1000));
      if (this._fade === 0 && this._prev) { gl.deleteTexture(this._prev.chan); this._prev = null; }
    }
    this.time = t;
    this._wantsPose = false;
    this._t32 = this.reducedTime(t);
    gl.enable(gl.RASTERIZER_DISCARD);
    if (h.structural) this._run("struct", h.structural);
    if (h.twigs) this._run("twig", h.twigs);
    if (h.leaves) this._run("leaf", h.leaves);
    gl.disable(gl.RASTERIZER_DISCARD);
    gl.useProgram(null);
    this.renderer.resetState();
  }

  _read(k, floats) {
    const gl = this.gl;
    const out = new Float32Array(floats);
    gl.bindBuffer(gl.COPY_READ_BUFFER, this._out[k]);
    gl.getBufferSubData(gl.COPY_READ_BUFFER, 0, out);
    gl.bindBuffer(gl.COPY_READ_BUFFER, null);
    this.renderer.resetState();
    return out;
  }

  /** The lamina world matrices of the last update, 16·L floats, column-major, leaf by
   * leaf: `leafwind poses`' `world` (the leaf's scale divided out, as the poses file has
   * it), read back from what the GPU computed. */
  laminaMatrices() {
    const h = this.header;
    const s = h.leaf_stride * 4;
    const raw = this._read("leaf", h.leaves * s);
    const rec = this.arrays.leaf_records;
    const out = new Float32Array(16 * h.leaves);
    for (let i = 0; i < h.leaves; i++) {
      const sc = rec[i * h.leaf_record + 18];  // i_disp.z: the leaf's scale
      for (let j = 0; j < 16; j++) out[16 * i + j] = j < 12 ? raw[i * s + j] / sc : raw[i * s + j];
    }
    return out;
  }

  /** The petiole draw matrices of the last update (16·L, column-major, the leaf's scale
   * in them: the petiole mesh goes through it as it is). */
  petioleMatrices() {
    const h = this.header;
    const s = h.leaf_stride * 4;
    const raw = this._read("leaf", h.leaves * s);
    const out = new Float32Array(16 * h.leaves);
    for (let i = 0; i < h.leaves; i++) out.set(raw.subarray(i * s + 16, i * s + 32), 16 * i);
    return out;
  }

  /** Every branch's world matrix of the last update (16·B, `branch_world` order). */
  branchMatrices() {
    const h = this.header;
    const out = new Float32Array(16 * h.branches);
    const put = (k, n, index) => {
      if (!n) return;
      const raw = this._read(k, n * 16);
      for (let i = 0; i < n; i++) out.set(raw.subarray(16 * i, 16 * i + 16), 16 * index[i]);
    };
    put("struct", h.structural, this.arrays.struct_index);
    put("twig", h.twigs, this.arrays.twig_index);
    return out;
  }

  // ------------------------------------------------------------ the draws
  _setupDraws(images) {
    const h = this.header;
    const A = this.arrays;
    const look = h.look;
    const ext = (k) => new THREE.ExternalTexture(this._tex[k]);
    this._ext = { leaf: ext("leaf"), twig: ext("twig"), struct: ext("struct") };
    const geometry = (name, count) => {
      const v = A[`mesh_${name}_vertices`];
      const g = new THREE.InstancedBufferGeometry();
      const ib = new THREE.InterleavedBuffer(v, 8);
      g.setAttribute("position", new THREE.InterleavedBufferAttribute(ib, 3, 0));
      g.setAttribute("normal", new THREE.InterleavedBufferAttribute(ib, 3, 3));
      g.setAttribute("uv", new THREE.InterleavedBufferAttribute(ib, 2, 6));
      g.setIndex(new THREE.BufferAttribute(A[`mesh_${name}_indices`], 1));
      g.instanceCount = count;
      return g;
    };
    const tex = (img) => {
      const t = new THREE.Texture(img);
      t.colorSpace = THREE.NoColorSpace;  // the shader linearises, as the native one does
      t.flipY = false;  // row 0 at v = 0, as the native renderer uploads it
      t.generateMipmaps = true;
      t.minFilter = THREE.LinearMipmapLinearFilter;
      t.anisotropy = 4;
      t.needsUpdate = true;
      return t;
    };
    const sun = new THREE.Vector3(...look.sun_direction).normalize();
    const common = () => ({
      u_sun_dir: { value: sun }, u_sun_color: { value: new THREE.Vector3(...look.sun_color) },
      u_sky_zenith: { value: new THREE.Vector3(...look.sky_zenith) },
      u_sky_horizon: { value: new THREE.Vector3(...look.sky_horizon) },
      u_ground_color: { value: new THREE.Vector3(...look.ground_color) },
      u_silhouette: { value: 0 }, ...lookUniforms(look),
    });
    this._materials = [];
    const material = (vs, fs, uniforms) => {
      const m = new THREE.ShaderMaterial({ glslVersion: THREE.GLSL3, vertexShader: vs,
        fragmentShader: fs, uniforms: { ...common(), ...uniforms }, side: THREE.DoubleSide });
      this._materials.push(m);
      return m;
    };
    const leafU = (slot) => ({
      u_pose: { value: this._ext.leaf }, u_per_row: { value: this._grids.leaf.per },
      u_stride: { value: h.leaf_stride }, u_slot: { value: slot },
      u_bend_on: { value: slot === 0 && h.flutter ? 1 : 0 },
      u_lamina: { value: new THREE.Vector3(...h.lamina_frame) },
      u_tex: { value: tex(images.upper) },
      u_tex_lower: { value: tex(images.lower ?? images.upper) },
      u_two_sided: { value: images.lower ? 1 : 0 },
      u_color: { value: new THREE.Vector3(...look.petiole_color) },
      u_part: { value: slot },
    });
    this.object = new THREE.Group();
    this.object.name = "leafwind";
    const mesh = (g, m, name) => {
      const o = new THREE.Mesh(g, m);
      o.frustumCulled = false;  // the pose pass moves them: no CPU bounds
      o.name = name;
      this.object.add(o);
      return o;
    };
    if (h.leaves) {
      mesh(geometry("lamina", h.leaves), material(leafVertex(h.glsl.bend), LIT_FRAGMENT, leafU(0)), "laminae");
      mesh(geometry("petiole", h.leaves), material(leafVertex(h.glsl.bend), LIT_FRAGMENT, leafU(1)), "petioles");
    }
    const bark = (k, n, sizes) => {
      const g = geometry("tube", n);
      g.setAttribute("i_size", new THREE.InstancedBufferAttribute(sizes, 4));
      mesh(g, material(BARK_VERTEX, LIT_FRAGMENT, {
        u_pose: { value: this._ext[k] }, u_per_row: { value: this._grids[k].per },
        u_color: { value: new THREE.Vector3(...look.bark_color) }, u_part: { value: 2 },
        u_tex: { value: null }, u_tex_lower: { value: null }, u_two_sided: { value: 0 },
      }), `bark-${k}`);
    };
    if (h.twigs) bark("twig", h.twigs, A.twig_size);
    if (h.structural) bark("struct", h.structural, A.struct_size);
  }

  /** Leaves white, everything else black (the page's silhouette mode). */
  setSilhouette(on) {
    this._silhouette = !!on;
    for (const m of this._materials) m.uniforms.u_silhouette.value = on ? 1 : 0;
  }

  dispose() {
    const gl = this.gl;
    for (const p of Object.values(this._progs)) gl.deleteProgram(p.program);
    for (const b of Object.values(this._out)) gl.deleteBuffer(b);
    for (const t of Object.values(this._tex)) gl.deleteTexture(t);
    for (const t of this._noiseTex.values()) gl.deleteTexture(t);
    gl.deleteTransformFeedback(this._tf);
    for (const o of this.object.children) { o.geometry.dispose(); o.material.dispose(); }
  }
}

// ---------------------------------------------------------------------- shaders
const POSE_FETCH = `
uniform highp sampler2D u_pose;
uniform int u_per_row;
mat4 pose_at(int i, int stride, int first) {
  ivec2 at = ivec2(stride * (i % u_per_row) + first, i / u_per_row);
  return mat4(texelFetch(u_pose, at, 0), texelFetch(u_pose, at + ivec2(1, 0), 0),
              texelFetch(u_pose, at + ivec2(2, 0), 0), texelFetch(u_pose, at + ivec2(3, 0), 0));
}
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
`;

// Laminae (slot 0, the blade bent by leafwind's bend.glsl) and petioles (slot 1).
function leafVertex(bend) {
  return `${POSE_FETCH}
uniform int u_stride;
uniform int u_slot;
uniform int u_bend_on;
uniform vec3 u_lamina;
${bend}
void main() {
  int i = gl_InstanceID;
  mat4 M = pose_at(i, u_stride, 4 * u_slot);
  vec3 p = position;
  vec3 n = normal;
  if (u_bend_on != 0) {
    vec2 bc = texelFetch(u_pose, ivec2(u_stride * (i % u_per_row) + 8, i / u_per_row), 0).xy;
    p = bend_lamina(p, bc, u_lamina, n);
  }
  vec4 w = M * vec4(p, 1.0);
  v_world = w.xyz;
  v_normal = transpose(inverse(mat3(M))) * n;
  v_uv = uv;
  gl_Position = projectionMatrix * viewMatrix * w;
}`;
}

const BARK_VERTEX = `${POSE_FETCH}
in vec4 i_size;  // base radius, length, top/base ratio
void main() {
  mat4 M = pose_at(gl_InstanceID, 4, 0);
  M = M * mat4(vec4(i_size.x, 0, 0, 0), vec4(0, i_size.x, 0, 0), vec4(0, 0, i_size.y, 0),
               vec4(0, 0, 0, 1));
  vec3 p = position;
  p.xy *= mix(1.0, i_size.z, clamp(position.z, 0.0, 1.0));
  vec4 w = M * vec4(p, 1.0);
  v_world = w.xyz;
  v_normal = transpose(inverse(mat3(M))) * normal;
  v_uv = uv;
  gl_Position = projectionMatrix * viewMatrix * w;
}`;

// The native filmic look's light (render/glsl/light.glsl), without shadows: sky radiance,
// hemispherical ambient, aerial perspective, ACES tone mapping and the sRGB encoding.
const LIGHT = `
layout(location = 0) out highp vec4 f_color;
uniform vec3 u_sun_dir;
uniform vec3 u_sun_color;
uniform vec3 u_sky_zenith;
uniform vec3 u_sky_horizon;
uniform vec3 u_ground_color;
uniform vec3 u_amb_sky;
uniform vec3 u_amb_ground;
uniform float u_exposure;
uniform float u_fog_density;
uniform int u_silhouette;
vec3 sky_radiance(vec3 dir) {
  float h = max(dir.y, 0.0);
  float air = (1.0 - h) * (1.0 - h) * (1.0 - h);
  vec3 c = mix(u_sky_zenith, u_sky_horizon, air);
  float mu = dot(dir, u_sun_dir);
  c *= 0.85 + 0.15 * mu * mu;
  const float g = 0.76;
  float q = 1.0 + g * g - 2.0 * g * mu;
  float hg = (1.0 - g * g) / (12.566371 * q * sqrt(q));
  c += u_sun_color * hg * (0.10 + 0.12 * air);
  return c;
}
vec3 sky(vec3 dir) {
  float mu = dot(dir, u_sun_dir);
  float cs = cos(radians(0.6));
  float disc = smoothstep(cs - (1.0 - cs) * 0.25, cs + (1.0 - cs) * 0.25, mu);
  return sky_radiance(dir) + u_sun_color * 40.0 * disc;
}
vec3 to_srgb(vec3 c) {
  vec3 x = c * u_exposure;
  x = clamp(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
  return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), x));
}
vec3 fog(vec3 c, vec3 world) {
  vec3 d = world - cameraPosition;
  vec3 flat_dir = normalize(vec3(d.x, 0.0, d.z) + vec3(0.0, 1e-6, 0.0));
  float T = exp(-u_fog_density * length(d));
  return c * T + sky_radiance(flat_dir) * (1.0 - T);
}
vec3 ambient(vec3 n) { return mix(u_amb_ground, u_amb_sky, 0.5 + 0.5 * n.y); }
`;

const LIT_FRAGMENT = `${LIGHT}
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
uniform sampler2D u_tex;
uniform sampler2D u_tex_lower;
uniform int u_two_sided;
uniform int u_part;   // 0 lamina, 1 petiole, 2 bark
uniform vec3 u_color;
uniform vec3 u_leaf_trans;
void main() {
  vec3 n = normalize(v_normal);
  vec3 v = normalize(cameraPosition - v_world);
  vec3 L = normalize(u_sun_dir);
  if (!gl_FrontFacing) n = -n;
  vec3 albedo = u_color;
  float trans = 0.0;
  if (u_part == 0) {
    vec4 tex = (gl_FrontFacing || u_two_sided == 0) ? texture(u_tex, v_uv) : texture(u_tex_lower, v_uv);
    if (tex.a < 0.5) discard;
    albedo = pow(tex.rgb, vec3(2.2));
    if (!gl_FrontFacing && u_two_sided == 0) albedo = mix(albedo, vec3(0.20, 0.27, 0.13), 0.55) * 1.25;
    trans = max(-dot(n, L), 0.0) * (0.45 + 1.6 * pow(max(dot(-v, L), 0.0), 6.0));
  }
  if (u_silhouette != 0) {
    f_color = u_part == 2 ? vec4(0.0, 0.0, 0.0, 1.0) : vec4(1.0);
    return;
  }
  float ndl = dot(n, L);
  vec3 h = normalize(L + v);
  vec3 col;
  if (u_part == 0) {
    float spec = (gl_FrontFacing ? 0.22 : 0.04) * pow(max(dot(n, h), 0.0), gl_FrontFacing ? 48.0 : 12.0)
                 * step(0.0, ndl);
    col = albedo * ambient(n) + u_sun_color * (albedo * max(ndl, 0.0) + albedo * u_leaf_trans * trans + spec);
  } else {
    float spec = 0.06 * pow(max(dot(n, h), 0.0), 24.0) * step(0.0, ndl);
    col = albedo * ambient(n) + u_sun_color * (albedo * max(ndl, 0.0) + spec);
  }
  f_color = vec4(to_srgb(fog(col, v_world)), 1.0);
}`;

function lookUniforms(look) {
  return {
    u_amb_sky: { value: new THREE.Vector3(...look.amb_sky) },
    u_amb_ground: { value: new THREE.Vector3(...look.amb_ground) },
    u_exposure: { value: look.exposure }, u_fog_density: { value: look.fog_density },
    u_leaf_trans: { value: new THREE.Vector3(...look.leaf_transmission) },
  };
}

/** A full-screen sky gradient and ray-cast ground plane (three.js Mesh, drawn first). */
export function skyAndGround(header) {
  const look = header.look;
  const m = new THREE.ShaderMaterial({
    glslVersion: THREE.GLSL3, depthWrite: false, depthTest: false,
    uniforms: {
      u_sun_dir: { value: new THREE.Vector3(...look.sun_direction).normalize() },
      u_sun_color: { value: new THREE.Vector3(...look.sun_color) },
      u_sky_zenith: { value: new THREE.Vector3(...look.sky_zenith) },
      u_sky_horizon: { value: new THREE.Vector3(...look.sky_horizon) },
      u_ground_color: { value: new THREE.Vector3(...look.ground_color) },
      u_silhouette: { value: 0 }, ...lookUniforms(look),
      u_inv_viewproj: { value: new THREE.Matrix4() },
      u_ground_y: { value: header.ground_y }, u_ground_on: { value: header.ground ? 1 : 0 },
      u_span: { value: header.span },
    },
    vertexShader: `out vec2 v_ndc;
void main() { v_ndc = position.xy; gl_Position = vec4(position.xy, 1.0, 1.0); }`,
    fragmentShader: `${LIGHT}
in vec2 v_ndc;
uniform mat4 u_inv_viewproj;
uniform float u_ground_y;
uniform int u_ground_on;
uniform float u_span;
float hash(vec2 p) { return fract(sin(dot(p, vec2(12.9898, 78.233))) * 43758.5453); }
float vnoise(vec2 p) {
  vec2 i = floor(p); vec2 f = fract(p); f = f * f * (3.0 - 2.0 * f);
  return mix(mix(hash(i), hash(i + vec2(1, 0)), f.x), mix(hash(i + vec2(0, 1)), hash(i + vec2(1, 1)), f.x), f.y);
}
void main() {
  if (u_silhouette != 0) { f_color = vec4(0.0, 0.0, 0.0, 1.0); return; }
  vec4 a = u_inv_viewproj * vec4(v_ndc, -1.0, 1.0);
  vec4 b = u_inv_viewproj * vec4(v_ndc, 1.0, 1.0);
  vec3 p0 = a.xyz / a.w;
  vec3 d = normalize(b.xyz / b.w - p0);
  vec3 col;
  if (u_ground_on != 0 && d.y < 0.0 && p0.y > u_ground_y) {
    float t = (u_ground_y - p0.y) / d.y;
    vec3 w = p0 + t * d;
    // Grass and soil: value noise at a few scales (metres), lush and dry patches.
    float n1 = vnoise(w.xz / 1.3), n2 = vnoise(w.xz / 13.0 + 3.1), n3 = vnoise(w.xz / 90.0 + 7.0);
    vec3 lush = u_ground_color * vec3(0.85, 1.00, 0.80);
    vec3 dry = u_ground_color * vec3(1.40, 1.15, 0.85);
    vec3 albedo = mix(lush, dry, smoothstep(0.40, 0.75, 0.55 * n2 + 0.45 * n3));
    albedo *= (0.70 + 0.60 * n1) * (0.80 + 0.40 * n2);
    col = albedo * (u_amb_sky + u_sun_color * max(u_sun_dir.y, 0.0));
    float hf = max(p0.y - u_ground_y, 1.6);
    col = fog(col, cameraPosition + d * (hf / -d.y));
  } else {
    col = sky(d);
  }
  f_color = vec4(to_srgb(col), 1.0);
}`,
  });
  const quad = new THREE.Mesh(new THREE.PlaneGeometry(2, 2), m);
  quad.frustumCulled = false;
  quad.renderOrder = -1;
  quad.onBeforeRender = (renderer, scene, camera) => {
    m.uniforms.u_inv_viewproj.value.multiplyMatrices(camera.matrixWorld, camera.projectionMatrixInverse);
  };
  return quad;
}
