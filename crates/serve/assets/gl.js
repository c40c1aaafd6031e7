// A small WebGL 1 renderer for the model's surfaces of revolution: orbit camera, Lambert
// shading, per-tissue colour and visibility, and a cut-away (half-space clip through the axis,
// with the inside faces drawn darker) like Dai et al. 2010, Fig. 8f.
// It only draws: the surfaces come from the server (Model::surfaces, or the live simulation's
// streamed vertex positions). For the live simulation it also maps the mouse to a vertex and a
// drag to a point in the plane facing the camera (pick, dragTarget).
"use strict";

const EyeGL = (() => {
  const VS = `
attribute vec3 pos; attribute vec3 nrm;
uniform mat4 mvp; uniform float psize; varying vec3 vN; varying vec3 vP;
void main() { vN = nrm; vP = pos; gl_Position = mvp * vec4(pos, 1.0); gl_PointSize = psize; }`;
  const FS = `
precision mediump float;
varying vec3 vN; varying vec3 vP;
uniform vec3 colour; uniform vec3 light; uniform float cut; uniform vec3 cutN; uniform float solid;
void main() {
  if (solid > 0.5) { gl_FragColor = vec4(colour, 1.0); return; }
  if (cut > 0.5 && dot(vP, cutN) > 0.0) discard;
  vec3 n = normalize(vN);
  if (!gl_FrontFacing) n = -n;
  float d = max(dot(n, normalize(light)), 0.0);
  vec3 c = colour * (0.35 + 0.65 * d);
  if (!gl_FrontFacing) c = colour * 0.55;
  gl_FragColor = vec4(c, 1.0);
}`;

  function mat4mul(a, b) {
    const o = new Float32Array(16);
    for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
      let s = 0; for (let k = 0; k < 4; k++) s += a[k * 4 + j] * b[i * 4 + k];
      o[i * 4 + j] = s;
    }
    return o;
  }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  }
  function lookAt(eye, c, up) {
    let z = [eye[0] - c[0], eye[1] - c[1], eye[2] - c[2]];
    let l = Math.hypot(...z); z = z.map(v => v / l);
    let x = [up[1] * z[2] - up[2] * z[1], up[2] * z[0] - up[0] * z[2], up[0] * z[1] - up[1] * z[0]];
    l = Math.hypot(...x); x = x.map(v => v / l);
    const y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]];
    return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -(x[0] * eye[0] + x[1] * eye[1] + x[2] * eye[2]), -(y[0] * eye[0] + y[1] * eye[1] + y[2] * eye[2]),
      -(z[0] * eye[0] + z[1] * eye[1] + z[2] * eye[2]), 1]);
  }

  // Parses the server's binary surface format ("EFS4", see the OpenAPI document): per tissue
  // its name, the hash of its data, and the data (u16 positions on the tissue's box and the
  // triangle indices, both as differences), or `same: true` when the server found the hash among those the client said
  // it holds.
  function parseSurfaces(buf) {
    const dv = new DataView(buf);
    const magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
    if (magic !== "EFS4") throw new Error("not an EFS4 surface stream");
    let o = 4; const n = dv.getUint32(o, true); o += 4;
    const out = [];
    for (let t = 0; t < n; t++) {
      const len = dv.getUint32(o, true); o += 4;
      const name = new TextDecoder().decode(new Uint8Array(buf, o, len)); o += len; o = (o + 3) & ~3;
      const lo = dv.getUint32(o, true), hi = dv.getUint32(o + 4, true); o += 8;
      const hash = hi.toString(16).padStart(8, "0") + lo.toString(16).padStart(8, "0");
      const nv = dv.getUint32(o, true); o += 4; const nt = dv.getUint32(o, true); o += 4;
      if (nv === 0xFFFFFFFF && nt === 0xFFFFFFFF) { out.push({ name, hash, same: true }); continue; }
      const w = dv.getUint32(o, true); o += 4;
      const box = new Float32Array(buf.slice(o, o + 24)); o += 24;
      const q = new Uint16Array(buf.slice(o, o + nv * 6)); o += nv * 6; o = (o + 3) & ~3;
      const d = w === 2 ? new Int16Array(buf.slice(o, o + nt * 6)) : new Int32Array(buf.slice(o, o + nt * 12));
      o += nt * 3 * w; o = (o + 3) & ~3;
      const pos = new Float32Array(3 * nv);
      const acc = [0, 0, 0];
      for (let i = 0; i < 3 * nv; i++) { const k = i % 3; acc[k] = (acc[k] + q[i]) & 0xFFFF; pos[i] = box[k] + acc[k] * box[3 + k]; }
      const idx = new Uint32Array(3 * nt);
      for (let i = 0, acc = 0; i < 3 * nt; i++) { acc += d[i]; idx[i] = acc; }
      out.push({ name, hash, pos, idx });
    }
    return out;
  }

  function normals(pos, idx) {
    const n = new Float32Array(pos.length);
    for (let t = 0; t < idx.length; t += 3) {
      const a = idx[t] * 3, b = idx[t + 1] * 3, c = idx[t + 2] * 3;
      const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
      const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      for (const k of [a, b, c]) { n[k] += nx; n[k + 1] += ny; n[k + 2] += nz; }
    }
    return n;
  }

  class Viewer {
    constructor(canvas, opts = {}) {
      this.canvas = canvas;
      const gl = canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: true });
      if (!gl) throw new Error("WebGL is not available");
      this.gl = gl;
      this.ext32 = gl.getExtension("OES_element_index_uint");
      const sh = (type, src) => {
        const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
        if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
        return s;
      };
      const p = gl.createProgram();
      gl.attachShader(p, sh(gl.VERTEX_SHADER, VS)); gl.attachShader(p, sh(gl.FRAGMENT_SHADER, FS));
      gl.linkProgram(p); this.prog = p;
      this.loc = {
        pos: gl.getAttribLocation(p, "pos"), nrm: gl.getAttribLocation(p, "nrm"),
        mvp: gl.getUniformLocation(p, "mvp"), colour: gl.getUniformLocation(p, "colour"),
        light: gl.getUniformLocation(p, "light"), cut: gl.getUniformLocation(p, "cut"), cutN: gl.getUniformLocation(p, "cutN"),
        psize: gl.getUniformLocation(p, "psize"), solid: gl.getUniformLocation(p, "solid"),
      };
      this.meshes = []; this.cutaway = opts.cutaway !== undefined ? opts.cutaway : true;
      // onDown(event) returning true takes the mouse (e.g. a vertex drag) instead of rotating.
      this.onDown = opts.onDown || null;
      // A highlighted vertex: { name, index } drawn as a point.
      this.marker = null;
      this.resetView();
      this.attach();
    }
    resetView() { this.yaw = -1.25; this.pitch = 0.3; this.dist = null; if (this.radius) this.dist = this.radius * 2.1; this.draw(); }
    attach() {
      let drag = null;
      this.canvas.addEventListener("mousedown", e => {
        if (this.onDown && this.onDown(e)) return;
        drag = [e.clientX, e.clientY];
      });
      window.addEventListener("mouseup", () => { drag = null; });
      window.addEventListener("mousemove", e => {
        if (!drag) return;
        this.yaw += (e.clientX - drag[0]) * 0.01; this.pitch += (e.clientY - drag[1]) * 0.01;
        this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch)); drag = [e.clientX, e.clientY]; this.draw();
      });
      this.canvas.addEventListener("wheel", e => {
        e.preventDefault(); if (this.dist) { this.dist *= Math.exp(e.deltaY * 0.001); this.draw(); }
      }, { passive: false });
    }
    // Replaces the drawn surfaces by `list`; an entry with `same: true` keeps the held mesh
    // with its hash (its GPU buffers too).
    setSurfaces(list, colours) {
      const gl = this.gl;
      const byName = new Map(this.meshes.map(m => [m.name, m]));
      const byHash = new Map(this.meshes.filter(m => m.hash).map(m => [m.hash, m]));
      const meshes = [], kept = new Set();
      for (const s of list) {
        if (s.same) {
          const m = byHash.get(s.hash);
          if (!m) throw new Error(`surface ${s.name}: the server sent no data and no copy is held`);
          meshes.push(m); kept.add(m); continue;
        }
        const vb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, vb); gl.bufferData(gl.ARRAY_BUFFER, s.pos, gl.STATIC_DRAW);
        const nb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, nb); gl.bufferData(gl.ARRAY_BUFFER, normals(s.pos, s.idx), gl.STATIC_DRAW);
        const ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
        const idx = this.ext32 ? s.idx : new Uint16Array(s.idx);
        gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
        const prev = byName.get(s.name);
        meshes.push({ name: s.name, hash: s.hash, vb, nb, ib, count: s.idx.length, pos: s.pos, idx: s.idx,
          visible: prev ? prev.visible : true,
          colour: prev ? prev.colour : (colours[s.name] || [200, 200, 200]).map(v => v / 255) });
      }
      for (const m of this.meshes) if (!kept.has(m)) { gl.deleteBuffer(m.vb); gl.deleteBuffer(m.nb); gl.deleteBuffer(m.ib); }
      this.meshes = meshes;
      if (!meshes.length) { this.centre = null; this.dist = null; this.draw(); return; }
      let lo = [1e9, 1e9, 1e9], hi = [-1e9, -1e9, -1e9];
      for (const s of meshes) {
        for (let i = 0; i < s.pos.length; i += 3) for (let k = 0; k < 3; k++) {
          lo[k] = Math.min(lo[k], s.pos[i + k]); hi[k] = Math.max(hi[k], s.pos[i + k]);
        }
      }
      this.centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
      this.radius = Math.max(1, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
      if (!this.dist) this.dist = this.radius * 2.1;
      this.draw();
    }
    // New vertex positions of mesh `name` (same vertices and triangles), e.g. a simulation frame.
    updatePositions(name, pos) {
      const m = this.meshes.find(x => x.name === name); if (!m) return;
      const gl = this.gl;
      m.pos = pos;
      gl.bindBuffer(gl.ARRAY_BUFFER, m.vb); gl.bufferData(gl.ARRAY_BUFFER, pos, gl.DYNAMIC_DRAW);
      gl.bindBuffer(gl.ARRAY_BUFFER, m.nb); gl.bufferData(gl.ARRAY_BUFFER, normals(pos, m.idx), gl.DYNAMIC_DRAW);
      this.draw();
    }
    // Screen position (CSS pixels in the canvas) and camera depth of a model point.
    project(p) {
      const m = this.mvp; if (!m) return null;
      const x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12], y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
      const w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
      const c = this.canvas;
      return [(x / w + 1) / 2 * c.clientWidth, (1 - y / w) / 2 * c.clientHeight, w];
    }
    // The vertex of mesh `name` nearest the camera among those within `px` pixels of (sx, sy)
    // (and not refused by `skip(i)`).
    pick(name, sx, sy, px, skip) {
      const m = this.meshes.find(x => x.name === name); if (!m || !this.mvp) return null;
      let best = null, bw = Infinity;
      for (let i = 0; i < m.pos.length / 3; i++) {
        const q = this.project([m.pos[3 * i], m.pos[3 * i + 1], m.pos[3 * i + 2]]);
        if (Math.hypot(q[0] - sx, q[1] - sy) <= px && q[2] < bw && !(skip && skip(i))) { bw = q[2]; best = i; }
      }
      return best;
    }
    // The point `p` moved by (dx, dy) screen pixels in the plane through it facing the camera.
    dragTarget(p, dx, dy) {
      const cam = this.cam, q = this.project(p); if (!cam || !q) return p;
      const k = q[2] * 2 * Math.tan(cam.fovy / 2) / Math.max(1, this.canvas.clientHeight);
      return [0, 1, 2].map(i => p[i] + k * (dx * cam.right[i] - dy * cam.up[i]));
    }
    draw() {
      const gl = this.gl, c = this.canvas;
      const w = c.clientWidth | 0, h = c.clientHeight | 0;
      if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
      gl.viewport(0, 0, c.width, c.height);
      gl.clearColor(0.11, 0.14, 0.15, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      if (!this.meshes.length || !this.centre) return;
      gl.enable(gl.DEPTH_TEST); gl.disable(gl.CULL_FACE);
      gl.useProgram(this.prog);
      // The model's z axis is the eye's symmetry axis; view it lying horizontally.
      const ce = this.centre, d = this.dist;
      const eye = [ce[0] + d * Math.cos(this.pitch) * Math.sin(this.yaw), ce[1] + d * Math.sin(this.pitch), ce[2] + d * Math.cos(this.pitch) * Math.cos(this.yaw)];
      const view = lookAt(eye, ce, [0, 1, 0]);
      // Near and far planes hug the model: depth precision matters where tissues share surfaces.
      const rr = this.radius * 1.2, near = Math.max(d * 0.02, d - rr), far = d + rr;
      const proj = perspective(0.7, c.width / Math.max(1, c.height), near, far);
      this.mvp = mat4mul(proj, view);
      this.cam = { fovy: 0.7, right: [view[0], view[4], view[8]], up: [view[1], view[5], view[9]] };
      gl.uniformMatrix4fv(this.loc.mvp, false, this.mvp);
      gl.uniform1f(this.loc.solid, 0); gl.uniform1f(this.loc.psize, 1);
      gl.uniform3f(this.loc.light, eye[0] - ce[0] + 3, eye[1] - ce[1] + 8, eye[2] - ce[2]);
      gl.uniform1f(this.loc.cut, this.cutaway ? 1 : 0);
      // The cut plane contains the symmetry axis (model z) and faces the camera.
      const nx = eye[0] - ce[0], ny = eye[1] - ce[1], nl = Math.hypot(nx, ny) || 1;
      gl.uniform3f(this.loc.cutN, nx / nl, ny / nl, 0);
      // Neighbouring tissues share their interface surfaces: a per-tissue depth offset
      // decides which colour shows there instead of z-fighting.
      gl.enable(gl.POLYGON_OFFSET_FILL);
      this.meshes.forEach((m, i) => {
        if (!m.visible) return;
        gl.polygonOffset(2 * (this.meshes.length - i), 16 * (this.meshes.length - i));
        gl.uniform3fv(this.loc.colour, m.colour);
        gl.bindBuffer(gl.ARRAY_BUFFER, m.vb); gl.enableVertexAttribArray(this.loc.pos); gl.vertexAttribPointer(this.loc.pos, 3, gl.FLOAT, false, 0, 0);
        gl.bindBuffer(gl.ARRAY_BUFFER, m.nb); gl.enableVertexAttribArray(this.loc.nrm); gl.vertexAttribPointer(this.loc.nrm, 3, gl.FLOAT, false, 0, 0);
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, m.ib);
        gl.drawElements(gl.TRIANGLES, m.count, this.ext32 ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT, 0);
      });
      gl.disable(gl.POLYGON_OFFSET_FILL);
      const mk = this.marker && this.meshes.find(x => x.name === this.marker.name);
      if (mk) {
        gl.disable(gl.DEPTH_TEST);
        gl.uniform1f(this.loc.solid, 1); gl.uniform1f(this.loc.psize, 9); gl.uniform1f(this.loc.cut, 0);
        gl.uniform3fv(this.loc.colour, [1, 0.09, 0.27]);
        gl.bindBuffer(gl.ARRAY_BUFFER, mk.vb); gl.vertexAttribPointer(this.loc.pos, 3, gl.FLOAT, false, 0, 0);
        gl.disableVertexAttribArray(this.loc.nrm); gl.vertexAttrib3f(this.loc.nrm, 0, 0, 1);
        gl.drawArrays(gl.POINTS, this.marker.index, 1);
      }
    }
  }
  return { Viewer, parseSurfaces };
})();
