// prtbake view: the baked transfer relit by the probe's SH in plain WebGL2 (no dependency, no
// network). The conventions are prtbake's (README "Conventions"; docs/runtime-viewer.md):
// real orthonormal SH with the Condon-Shortley phase, index l(l+1)+m, z polar axis, asset space;
// exit radiance L_o = sum_i T_i L'_i per channel with L' the light rotated by R (a lobe about d
// moves to R d). The camera, tone map and heat map are those of `prtbake render`
// (prt_core::preview, crates/prtbake/src/draw).
"use strict";

// ---- data ---------------------------------------------------------------------------------
const DATA = JSON.parse(document.getElementById("prt-data").textContent);

function b64bytes(s) {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

// The meshes of the GLB prtbake wrote (prt_io::gltf): one primitive each, tightly packed views.
function parseGlb(bytes) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const jlen = dv.getUint32(12, true);
  const doc = JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + jlen)));
  const binStart = 20 + jlen + 8;
  const sizes = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
  const accessor = (i) => {
    const a = doc.accessors[i];
    const v = doc.bufferViews[a.bufferView];
    const off = bytes.byteOffset + binStart + (v.byteOffset || 0) + (a.byteOffset || 0);
    const n = a.count * sizes[a.type];
    if (a.componentType === 5126) return new Float32Array(bytes.buffer, off, n);
    if (a.componentType === 5125) return new Uint32Array(bytes.buffer, off, n);
    return new Uint16Array(bytes.buffer, off, n);
  };
  const ex = doc.extras.prtbake;
  const meshes = doc.meshes.map((m) => {
    const p = m.primitives[0];
    const attrs = {};
    for (const [name, i] of Object.entries(p.attributes)) attrs[name] = accessor(i);
    return { name: m.name, attrs, indices: accessor(p.indices), count: doc.accessors[p.indices].count };
  });
  return { extras: ex, meshes };
}

// ---- SH, l <= 3 (the runtime's band limit) ----------------------------------------------------
// Real orthonormal SH with the Condon-Shortley phase at a unit direction, index l(l+1)+m.
function shBasis(bands, x, y, z) {
  const PI = Math.PI;
  const out = [0.5 * Math.sqrt(1 / PI)];
  if (bands > 1) {
    const c1 = Math.sqrt(3 / (4 * PI));
    out.push(-c1 * y, c1 * z, -c1 * x);
  }
  if (bands > 2) {
    const a = 0.5 * Math.sqrt(15 / PI), b = 0.25 * Math.sqrt(5 / PI), c = 0.25 * Math.sqrt(15 / PI);
    out.push(a * x * y, -a * y * z, b * (3 * z * z - 1), -a * x * z, c * (x * x - y * y));
  }
  if (bands > 3) {
    const a = 0.25 * Math.sqrt(35 / (2 * PI)), b = 0.5 * Math.sqrt(105 / PI);
    const c = 0.25 * Math.sqrt(21 / (2 * PI)), d = 0.25 * Math.sqrt(7 / PI), e = 0.25 * Math.sqrt(105 / PI);
    out.push(-a * y * (3 * x * x - y * y), b * x * y * z, -c * y * (5 * z * z - 1), d * z * (5 * z * z - 3),
      -c * x * (5 * z * z - 1), e * z * (x * x - y * y), -a * x * (x * x - 3 * y * y));
  }
  return out;
}

// Gauss-Legendre (4 nodes in z) x 8 uniform nodes in phi: exact for spherical polynomials of
// degree <= 7, so for the products y_i(R w) f(w) of two band-limited functions of l <= 3.
const QUAD = (() => {
  const gz = [[-0.8611363115940526, 0.3478548451374538], [-0.3399810435848563, 0.6521451548625461],
    [0.3399810435848563, 0.6521451548625461], [0.8611363115940526, 0.3478548451374538]];
  const nodes = [];
  for (const [z, wz] of gz) {
    const s = Math.sqrt(1 - z * z);
    for (let k = 0; k < 8; k++) {
      const phi = (2 * Math.PI * k) / 8;
      nodes.push({ d: [s * Math.cos(phi), s * Math.sin(phi), z], w: (wz * 2 * Math.PI) / 8 });
    }
  }
  return nodes;
})();

// Quaternion [x, y, z, w] helpers (glam's convention: q * v rotates v).
const qmul = (a, b) => [
  a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
  a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
  a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
  a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
];
const qaxis = (ax, rad) => {
  const s = Math.sin(rad / 2);
  return [ax[0] * s, ax[1] * s, ax[2] * s, Math.cos(rad / 2)];
};
const qnorm = (q) => {
  const n = Math.hypot(q[0], q[1], q[2], q[3]);
  return q.map((c) => c / n);
};
function qrot(q, v) {
  const [x, y, z, w] = q;
  const t = [2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])];
  return [v[0] + w * t[0] + (y * t[2] - z * t[1]), v[1] + w * t[1] + (z * t[0] - x * t[2]),
    v[2] + w * t[2] + (x * t[1] - y * t[0])];
}

// The light rotated by q: g(w) = f(R^T w), g_i = sum_k w_k y_i(R w_k) f(w_k) (exact, see QUAD).
function rotateSh(bands, sh, q) {
  const n = bands * bands;
  const out = Array.from({ length: n }, () => [0, 0, 0]);
  for (const { d, w } of QUAD) {
    const y = shBasis(bands, d[0], d[1], d[2]);
    const f = [0, 0, 0];
    for (let i = 0; i < n; i++) for (let c = 0; c < 3; c++) f[c] += sh[i][c] * y[i];
    const r = qrot(q, d);
    const yr = shBasis(bands, r[0], r[1], r[2]);
    for (let i = 0; i < n; i++) for (let c = 0; c < 3; c++) out[i][c] += w * yr[i] * f[c];
  }
  return out;
}

// `--rotate-light AXIS:DEG` arguments, composed in the order given (crates/prtbake/src/args.rs).
function parseRotations(list, up) {
  let q = [0, 0, 0, 1];
  for (const a of list) {
    const [axis, deg] = a.split(":");
    const ax = { x: [1, 0, 0], y: [0, 1, 0], z: [0, 0, 1], up: up === "Z" ? [0, 0, 1] : [0, 1, 0] }[axis.trim().toLowerCase()];
    const d = Number(deg);
    if (!ax || !Number.isFinite(d)) throw new Error(`--rotate-light '${a}': expected AXIS:DEGREES, AXIS x, y, z or up`);
    q = qmul(qaxis(ax, (d * Math.PI) / 180), q);
  }
  return qnorm(q);
}

// ---- camera (prt_core::preview::Camera::framed) -----------------------------------------------
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function scale(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
function unit(a) { const n = Math.hypot(a[0], a[1], a[2]); return scale(a, 1 / n); }

function framedCamera(bounds, up, az, el, dist, fovDeg, width, height) {
  const [lo, hi] = bounds;
  const c = scale([lo[0] + hi[0], lo[1] + hi[1], lo[2] + hi[2]], 0.5);
  const [h1, h2, u] = up === "Z" ? [[1, 0, 0], [0, 1, 0], [0, 0, 1]] : [[1, 0, 0], [0, 0, -1], [0, 1, 0]];
  const a = (az * Math.PI) / 180, e = (el * Math.PI) / 180;
  const dir = [0, 1, 2].map((k) => Math.cos(e) * Math.cos(a) * h1[k] + Math.cos(e) * Math.sin(a) * h2[k] + Math.sin(e) * u[k]);
  const forward = scale(dir, -1);
  let right = cross(forward, u);
  right = Math.hypot(...right) > 0 ? unit(right) : h2;
  const camUp = cross(right, forward);
  const tanV = Math.tan((0.5 * fovDeg * Math.PI) / 180);
  const tanH = (tanV * width) / height;
  let d = 0, near = 0;
  for (let k = 0; k < 8; k++) {
    const p = sub([k & 1 ? hi[0] : lo[0], k & 2 ? hi[1] : lo[1], k & 4 ? hi[2] : lo[2]], c);
    const z = dot(p, dir);
    d = Math.max(d, z + (1.05 * Math.abs(dot(p, right))) / tanH, z + (1.05 * Math.abs(dot(p, camUp))) / tanV);
    near = Math.max(near, z);
  }
  const extent = Math.max(Math.hypot(...sub(hi, lo)), 1e-30);
  d = Math.max(d, near + 1e-3 * extent) * dist;
  const eye = [0, 1, 2].map((k) => c[k] + d * dir[k]);
  // Depth range: the box lies within [d - r, d + r] of the eye along any ray.
  const r = 0.5 * extent;
  return { eye, forward, right, up: camUp, tanV, tanH, near: Math.max((d - r) * 0.5, d * 1e-4), far: (d + r) * 1.5 };
}

// Column-major view-projection: clip = P V p with x_ndc = p.right / (z tanH), y_ndc = p.up / (z tanV).
function viewProj(cam) {
  const { eye, forward: f, right: r, up: u, tanV, tanH, near: n, far: fa } = cam;
  const tx = -dot(r, eye), ty = -dot(u, eye), tz = dot(f, eye);
  const V = [r[0], u[0], -f[0], 0, r[1], u[1], -f[1], 0, r[2], u[2], -f[2], 0, tx, ty, tz, 1];
  const P = [1 / tanH, 0, 0, 0, 0, 1 / tanV, 0, 0, 0, 0, -(fa + n) / (fa - n), -1, 0, 0, (-2 * fa * n) / (fa - n), 0];
  const M = new Float32Array(16);
  for (let col = 0; col < 4; col++)
    for (let row = 0; row < 4; row++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += P[k * 4 + row] * V[col * 4 + k];
      M[col * 4 + row] = s;
    }
  return M;
}

// ---- WebGL2 ---------------------------------------------------------------------------------
const VS = `#version 300 es
// prt_transfer_dot: the run-time dot product sum_i T_i L_i of one channel, 4 coefficients per vec4.
float prt_transfer_dot(vec4 t0, vec4 t1, vec4 t2, vec4 t3, vec4 l0, vec4 l1, vec4 l2, vec4 l3) {
  return dot(t0, l0) + dot(t1, l1) + dot(t2, l2) + dot(t3, l3);
}
uniform mat4 uViewProj;
uniform vec4 uL[12];   // rotated light: channel c, coefficients 4j..4j+3 at uL[4c + j]
uniform bool uRgb;     // RGB transfer (else grey: one vector for all three channels)
uniform vec3 uEye, uForward;
in vec3 aPos;
in vec4 aT0, aT1, aT2, aT3, aG0, aG1, aG2, aG3, aB0, aB1, aB2, aB3;
in float aErr;
out vec3 vRad;
out float vErr;
out float vDepth;
void main() {
  vec4 g0 = uRgb ? aG0 : aT0, g1 = uRgb ? aG1 : aT1, g2 = uRgb ? aG2 : aT2, g3 = uRgb ? aG3 : aT3;
  vec4 b0 = uRgb ? aB0 : aT0, b1 = uRgb ? aB1 : aT1, b2 = uRgb ? aB2 : aT2, b3 = uRgb ? aB3 : aT3;
  vRad = vec3(prt_transfer_dot(aT0, aT1, aT2, aT3, uL[0], uL[1], uL[2], uL[3]),
              prt_transfer_dot(g0, g1, g2, g3, uL[4], uL[5], uL[6], uL[7]),
              prt_transfer_dot(b0, b1, b2, b3, uL[8], uL[9], uL[10], uL[11]));
  vErr = aErr;
  vDepth = dot(aPos - uEye, uForward);
  gl_Position = uViewProj * vec4(aPos, 1.0);
}`;

const FS = `#version 300 es
precision highp float;
uniform int uMode;        // 0 linear radiance (read back), 1 tone-mapped sRGB, 2 error heat map, 3 depth
uniform float uExposure;  // k of 1 - exp(-k x)
uniform float uNegTol;    // negatives below -uNegTol are ringing: magenta
uniform float uErrMax;
in vec3 vRad;
in float vErr;
in float vDepth;
out vec4 outColor;
float srgb(float v) {
  v = clamp(v, 0.0, 1.0);
  return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
}
vec3 heat(float v) {
  vec3 stops[9] = vec3[9](vec3(68, 1, 84), vec3(71, 44, 122), vec3(59, 81, 139), vec3(44, 113, 142),
    vec3(33, 144, 141), vec3(39, 173, 129), vec3(92, 200, 99), vec3(170, 220, 50), vec3(253, 231, 37));
  float x = clamp(v, 0.0, 1.0) * 8.0;
  int i = min(int(floor(x)), 7);
  return mix(stops[i], stops[i + 1], x - float(i)) / 255.0;
}
void main() {
  if (uMode == 0) { outColor = vec4(vRad, 1.0); return; }
  if (uMode == 3) { outColor = vec4(vDepth, 0.0, 0.0, 1.0); return; }
  if (uMode == 2) { outColor = vec4(heat(vErr / uErrMax), 1.0); return; }
  float m = min(vRad.r, min(vRad.g, vRad.b));
  if (m < -uNegTol) {
    float v = 0.25 + 0.75 * (1.0 - exp(-uExposure * -m));
    outColor = vec4(srgb(v), 0.0, srgb(v), 1.0);
    return;
  }
  vec3 t = 1.0 - exp(-uExposure * max(vRad, 0.0));
  outColor = vec4(srgb(t.r), srgb(t.g), srgb(t.b), 1.0);
}`;

function compile(gl, type, src) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}

class Viewer {
  constructor(canvas, data) {
    this.data = data;
    const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true });
    if (!gl) throw new Error("WebGL2 is not available");
    this.gl = gl;
    this.floatTargets = !!gl.getExtension("EXT_color_buffer_float");
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    this.prog = prog;
    const glb = parseGlb(b64bytes(data.glb));
    this.ex = glb.extras;
    this.bands = this.ex.bands;
    this.rgb = this.ex.channels === 3;
    this.meshes = glb.meshes.map((m) => this.upload(m));
    this.rotation = parseRotations(data.rotateLight || [], data.up);
    this.exposureEv = 0;
    this.mode = 1;
  }

  // The mesh's GLB attributes as GL buffers, and its vertex array for the built-in program.
  upload(m) {
    const gl = this.gl;
    const nv = m.attrs.POSITION.length / 3;
    const buffers = {};
    for (const [name, data] of Object.entries(m.attrs)) {
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      buffers[name] = { buf, size: data.length / nv };
    }
    const ibo = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, m.indices, gl.STATIC_DRAW);
    const mesh = { buffers, ibo, count: m.count, type: m.indices instanceof Uint32Array ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT };
    const names = this.ex.attributes.transfer;
    const own = { aPos: "POSITION", aErr: this.ex.attributes.error };
    ["aT", "aG", "aB"].forEach((prefix, c) => {
      for (let j = 0; j < 4; j++) own[prefix + j] = (names[c] || [])[j];
    });
    mesh.vao = this.vertexArray(this.prog, mesh, (a) => own[a]);
    return mesh;
  }

  // A vertex array binding every active attribute of `prog` to the glTF attribute `source(name)`
  // names (an attribute the mesh lacks reads the constant 0).
  vertexArray(prog, mesh, source) {
    const gl = this.gl;
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const n = gl.getProgramParameter(prog, gl.ACTIVE_ATTRIBUTES);
    for (let i = 0; i < n; i++) {
      const name = gl.getActiveAttrib(prog, i).name;
      const loc = gl.getAttribLocation(prog, name);
      const b = mesh.buffers[source(name)];
      if (!b) {
        gl.disableVertexAttribArray(loc);
        gl.vertexAttrib4f(loc, 0, 0, 0, 0);
        continue;
      }
      gl.bindBuffer(gl.ARRAY_BUFFER, b.buf);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, b.size, gl.FLOAT, false, 0, 0);
    }
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, mesh.ibo);
    gl.bindVertexArray(null);
    return vao;
  }

  // The rotated light packed as uL (channel-major vec4s, zero past bands^2).
  lightUniform() {
    const l = rotateSh(this.bands, this.data.lightSh, this.rotation);
    const u = new Float32Array(48);
    for (let c = 0; c < 3; c++) for (let i = 0; i < l.length; i++) u[16 * c + i] = l[i][c];
    return u;
  }

  draw(width, height, mode, camera) {
    const gl = this.gl;
    const d = this.data;
    const cam = framedCamera(d.bounds, d.up, camera.az, camera.el, camera.dist, d.fov, width, height);
    gl.viewport(0, 0, width, height);
    gl.clearColor(...(mode === 0 ? [0, 0, 0, 0] : mode === 2 ? [40 / 255, 40 / 255, 40 / 255, 1] : [0.12, 0.12, 0.12, 1]));
    gl.clearDepth(1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    gl.useProgram(this.prog);
    const loc = (n) => gl.getUniformLocation(this.prog, n);
    gl.uniformMatrix4fv(loc("uViewProj"), false, viewProj(cam));
    gl.uniform4fv(loc("uL"), this.lightUniform());
    gl.uniform1i(loc("uRgb"), this.rgb ? 1 : 0);
    gl.uniform3fv(loc("uEye"), cam.eye);
    gl.uniform3fv(loc("uForward"), cam.forward);
    gl.uniform1i(loc("uMode"), mode);
    gl.uniform1f(loc("uExposure"), d.exposure * Math.pow(2, this.exposureEv));
    gl.uniform1f(loc("uNegTol"), d.negativeTolerance * d.keyLuminance);
    gl.uniform1f(loc("uErrMax"), d.errorMax);
    for (const m of this.meshes) {
      gl.bindVertexArray(m.vao);
      gl.drawElements(gl.TRIANGLES, m.count, m.type, 0);
    }
    gl.bindVertexArray(null);
    return cam;
  }

  // Linear radiance and coverage of `w x h` pixels, row 0 on top (prtbake render's EXR
  // layout), from a float render target (RGBA32F) where the browser has one, else 8-bit; `mode`
  // 3 draws the depth along the view direction instead (in R). `aa` is `render --aa`: the
  // picture is drawn at aa x the size and each aa x aa block averaged, so the samples sit at the
  // sub-pixel centres (i + 0.5) / aa that render traces; A is then the coverage.
  renderLinear(w, h, camera, mode = 0, aa = 1) {
    return this.readBack(w, h, aa, (W, H) => this.draw(W, H, mode, camera));
  }

  // The same with MaterialX's generated ESSL of the prtbake graph (`m`: {vertex, pixel,
  // uniforms: {name: value}, light: the prefix of the light inputs' uniforms}): its
  // `i_geomprop_prt_transfer{V|R|G|B}k` inputs read `_PRT_T{k}` / `_PRT_T{k}_{R|G|B}`, its light
  // inputs the rotated light, and its pixel output is read back as the exit radiance.
  renderMaterialX(w, h, camera, m, aa = 1) {
    const gl = this.gl;
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, m.vertex));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, m.pixel));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    const source = (a) => {
      if (a === "i_position") return "POSITION";
      if (a === "i_normal") return "NORMAL";
      const g = /^i_geomprop_prt_transfer([VRGB])(\d+)$/.exec(a);
      if (!g) throw new Error(`MaterialX vertex input ${a}: not a prtbake vector primvar`);
      return g[1] === "V" ? `_PRT_T${g[2]}` : `_PRT_T${g[2]}_${g[1]}`;
    };
    const vaos = this.meshes.map((mesh) => this.vertexArray(prog, mesh, source));
    const light = rotateSh(this.bands, this.data.lightSh, this.rotation);
    return this.readBack(w, h, aa, (W, H) => {
      const d = this.data;
      const cam = framedCamera(d.bounds, d.up, camera.az, camera.el, camera.dist, d.fov, W, H);
      gl.viewport(0, 0, W, H);
      gl.clearColor(0, 0, 0, 0);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.disable(gl.CULL_FACE);
      gl.useProgram(prog);
      const loc = (n) => gl.getUniformLocation(prog, n);
      gl.uniformMatrix4fv(loc("u_worldMatrix"), false, new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]));
      gl.uniformMatrix4fv(loc("u_viewProjectionMatrix"), false, viewProj(cam));
      for (const [name, v] of Object.entries(m.uniforms || {})) {
        if (typeof v === "number") gl.uniform1f(loc(name), v);
        else if (v.length === 3) gl.uniform3fv(loc(name), v);
      }
      for (let i = 0; i < light.length; i++) gl.uniform3fv(loc(`${m.light}${i}`), light[i]);
      vaos.forEach((vao, k) => {
        gl.bindVertexArray(vao);
        gl.drawElements(gl.TRIANGLES, this.meshes[k].count, this.meshes[k].type, 0);
      });
      gl.bindVertexArray(null);
    });
  }

  readBack(w, h, aa, drawAt) {
    const gl = this.gl;
    const [width, height] = [w * aa, h * aa];
    const fb = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    const color = gl.createRenderbuffer();
    gl.bindRenderbuffer(gl.RENDERBUFFER, color);
    gl.renderbufferStorage(gl.RENDERBUFFER, this.floatTargets ? gl.RGBA32F : gl.RGBA8, width, height);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.RENDERBUFFER, color);
    const depth = gl.createRenderbuffer();
    gl.bindRenderbuffer(gl.RENDERBUFFER, depth);
    gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT32F, width, height);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, depth);
    if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) throw new Error("incomplete framebuffer");
    drawAt(width, height);
    let px;
    if (this.floatTargets) {
      px = new Float32Array(width * height * 4);
      gl.readPixels(0, 0, width, height, gl.RGBA, gl.FLOAT, px);
    } else {
      const b = new Uint8Array(width * height * 4);
      gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, b);
      px = Float32Array.from(b, (x) => x / 255);
    }
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.deleteFramebuffer(fb);
    gl.deleteRenderbuffer(color);
    gl.deleteRenderbuffer(depth);
    const out = new Float32Array(w * h * 4);
    const n = aa * aa;
    for (let y = 0; y < h; y++)
      for (let x = 0; x < w; x++)
        for (let sy = 0; sy < aa; sy++)
          for (let sx = 0; sx < aa; sx++) {
            const src = ((height - 1 - (y * aa + sy)) * width + x * aa + sx) * 4;
            for (let c = 0; c < 4; c++) out[(y * w + x) * 4 + c] += px[src + c] / n;
          }
    return { width: w, height: h, float: this.floatTargets, rgba: out };
  }
}

// ---- page -----------------------------------------------------------------------------------
function main() {
  const canvas = document.getElementById("view");
  const status = document.getElementById("status");
  let v;
  try {
    v = new Viewer(canvas, DATA);
  } catch (e) {
    status.textContent = `cannot draw: ${e.message}`;
    window.prtbake = { error: String(e.message) };
    return;
  }
  const camera = { az: DATA.camera[0], el: DATA.camera[1], dist: DATA.camera[2] };
  const redraw = () => {
    v.draw(canvas.width, canvas.height, v.mode, camera);
    const q = v.rotation.map((c) => c.toFixed(4)).join(", ");
    status.textContent = `${DATA.title}: ${v.bands} bands, ${v.rgb ? "RGB" : "grey"} ${v.ex.kind} transfer; light rotation quaternion [${q}] (x, y, z, w)`;
  };
  const up = DATA.up === "Z" ? [0, 0, 1] : [0, 1, 0];
  let last = null;
  canvas.addEventListener("pointerdown", (e) => { last = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { last = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!last) return;
    const [dx, dy] = [e.clientX - last[0], e.clientY - last[1]];
    last = [e.clientX, e.clientY];
    const cam = framedCamera(DATA.bounds, DATA.up, camera.az, camera.el, camera.dist, DATA.fov, canvas.width, canvas.height);
    // Horizontal drags turn the light about the up axis, vertical ones about the camera's right.
    const q = qmul(qaxis(cam.right, (dy * Math.PI) / 360), qaxis(up, (dx * Math.PI) / 360));
    v.rotation = qnorm(qmul(q, v.rotation));
    redraw();
  });
  const ev = document.getElementById("exposure");
  ev.addEventListener("input", () => { v.exposureEv = Number(ev.value); document.getElementById("ev").textContent = `${Number(ev.value).toFixed(1)} EV`; redraw(); });
  const mode = document.getElementById("mode");
  mode.addEventListener("change", () => { v.mode = Number(mode.value); redraw(); });
  const rot = document.getElementById("rotate");
  rot.addEventListener("change", () => {
    try {
      v.rotation = parseRotations(rot.value.split(/\s+/).filter((s) => s), DATA.up);
      redraw();
    } catch (e) { status.textContent = e.message; }
  });
  document.getElementById("reset").addEventListener("click", () => { v.rotation = parseRotations(DATA.rotateLight || [], DATA.up); rot.value = (DATA.rotateLight || []).join(" "); redraw(); });
  rot.value = (DATA.rotateLight || []).join(" ");
  redraw();
  // For scripts (tests/node/render_page.mjs): the same drawing at any size and light rotation,
  // and optionally MaterialX's generated ESSL of the graph (`materialx`, see renderMaterialX).
  window.prtbake = {
    ready: true,
    floatTargets: v.floatTargets,
    renderLinear(opts) {
      v.rotation = parseRotations(opts.rotateLight || [], DATA.up);
      const cam = opts.camera || DATA.camera;
      const c = { az: cam[0], el: cam[1], dist: cam[2] };
      const r = v.renderLinear(opts.width, opts.height, c, 0, opts.aa || 1);
      const depth = v.renderLinear(opts.width, opts.height, c, 3, opts.aa || 1);
      const mtlx = opts.materialx ? v.renderMaterialX(opts.width, opts.height, c, opts.materialx, opts.aa || 1) : null;
      redraw();
      const b64 = (f) => {
        const bytes = new Uint8Array(f.buffer);
        let s = "";
        for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
        return btoa(s);
      };
      return { width: r.width, height: r.height, float: r.float, rgba: b64(r.rgba), depth: b64(depth.rgba),
        materialx: mtlx && b64(mtlx.rgba) };
    },
  };
}
main();
