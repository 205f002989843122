// viewer.js: the tool in 3D on the job page, a small WebGL viewer of our own (no
// three.js: the dashboard is three embedded files and `cargo build` needs no npm). It
// reads the GLB the job keeps (tool.glb: the body and the graspable part, each a mesh with
// its colour, Y-up, metres), draws it flat-shaded under a head light, turns it by dragging
// and zooms with the wheel. After each frame that is not mid-drag it counts the colours it
// drew into canvas.dataset.colours, so a test can tell a drawn tool from a blank canvas.
"use strict";

(function () {
  const VERTEX = `
    attribute vec3 position;
    attribute vec3 normal;
    attribute vec3 colour;
    uniform mat4 mvp;
    varying vec3 vNormal;
    varying vec3 vColour;
    void main() {
      vNormal = normal;
      vColour = colour;
      gl_Position = mvp * vec4(position, 1.0);
    }`;
  const FRAGMENT = `
    precision mediump float;
    uniform vec3 light;
    varying vec3 vNormal;
    varying vec3 vColour;
    void main() {
      float lit = 0.35 + 0.65 * abs(dot(normalize(vNormal), light));
      gl_FragColor = vec4(vColour * lit, 1.0);
    }`;

  // The meshes of a GLB: for each node's mesh, its triangles' corners and its colour (sRGB).
  function parseGlb(buffer) {
    const view = new DataView(buffer);
    if (buffer.byteLength < 20 || view.getUint32(0, true) !== 0x46546c67) throw new Error("not a GLB file");
    const jsonLength = view.getUint32(12, true);
    const doc = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 20, jsonLength)));
    const binStart = 20 + jsonLength + 8;
    const accessor = (i, Kind, width) => {
      const a = doc.accessors[i];
      const v = doc.bufferViews[a.bufferView];
      return new Kind(buffer, binStart + (v.byteOffset || 0) + (a.byteOffset || 0), a.count * width);
    };
    const meshes = [];
    for (const node of doc.nodes || []) {
      if (node.mesh === undefined) continue;
      for (const p of doc.meshes[node.mesh].primitives) {
        const positions = accessor(p.attributes.POSITION, Float32Array, 3);
        const type = doc.accessors[p.indices].componentType;
        const indices = accessor(p.indices, type === 5123 ? Uint16Array : Uint32Array, 1);
        const factor = ((doc.materials || [])[p.material] || {}).pbrMetallicRoughness || {};
        const linear = factor.baseColorFactor || [0.6, 0.6, 0.6, 1];
        const colour = linear.slice(0, 3).map((c) => Math.pow(c, 1 / 2.2));
        meshes.push({ name: node.name || "", positions, indices, colour });
      }
    }
    return meshes;
  }

  // Flat shading: every triangle's three corners with its face normal and its mesh's colour.
  function flatten(meshes) {
    const count = meshes.reduce((n, m) => n + m.indices.length, 0);
    const pos = new Float32Array(count * 3), nor = new Float32Array(count * 3), col = new Float32Array(count * 3);
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    let k = 0;
    for (const m of meshes) {
      for (let t = 0; t < m.indices.length; t += 3) {
        const c = [0, 1, 2].map((j) => Array.from(m.positions.subarray(m.indices[t + j] * 3, m.indices[t + j] * 3 + 3)));
        const u = c[1].map((x, i) => x - c[0][i]), v = c[2].map((x, i) => x - c[0][i]);
        const n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        const len = Math.hypot(...n) || 1;
        for (const p of c) {
          pos.set(p, k * 3);
          nor.set(n.map((x) => x / len), k * 3);
          col.set(m.colour, k * 3);
          for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], p[i]); hi[i] = Math.max(hi[i], p[i]); }
          k++;
        }
      }
    }
    const centre = lo.map((x, i) => (x + hi[i]) / 2);
    const radius = Math.max(1e-4, Math.hypot(...hi.map((x, i) => x - lo[i])) / 2);
    return { pos, nor, col, count, centre, radius };
  }

  const sub = (a, b) => a.map((x, i) => x - b[i]);
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const unit = (a) => { const l = Math.hypot(...a) || 1; return a.map((x) => x / l); };
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

  // Column-major perspective times look-at, as WebGL wants.
  function viewProjection(eye, target, aspect, near, far) {
    const f = unit(sub(target, eye)), s = unit(cross(f, [0, 1, 0])), u = cross(s, f);
    const view = [s[0], u[0], -f[0], 0, s[1], u[1], -f[1], 0, s[2], u[2], -f[2], 0,
      -dot(s, eye), -dot(u, eye), dot(f, eye), 1];
    const t = 1 / Math.tan(Math.PI / 8);
    const proj = [t / aspect, 0, 0, 0, 0, t, 0, 0, 0, 0, (far + near) / (near - far), -1, 0, 0, (2 * far * near) / (near - far), 0];
    const out = new Array(16).fill(0);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) out[c * 4 + r] += proj[k * 4 + r] * view[c * 4 + k];
    return { matrix: new Float32Array(out), forward: f };
  }

  class ToolViewer {
    constructor(canvas) {
      this.canvas = canvas;
      const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
      if (!gl) throw new Error("this browser has no WebGL, so the 3D view is off (the renders above show the tool)");
      this.gl = gl;
      this.yaw = 0.7;
      this.pitch = 0.45;
      this.zoom = 1;
      const shader = (kind, text) => {
        const s = gl.createShader(kind);
        gl.shaderSource(s, text);
        gl.compileShader(s);
        if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
        return s;
      };
      const program = gl.createProgram();
      gl.attachShader(program, shader(gl.VERTEX_SHADER, VERTEX));
      gl.attachShader(program, shader(gl.FRAGMENT_SHADER, FRAGMENT));
      gl.linkProgram(program);
      if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
      this.program = program;
      this.listen();
    }

    load(buffer) {
      const meshes = parseGlb(buffer);
      this.mesh = flatten(meshes);
      this.parts = meshes.map((m) => m.name);
      const gl = this.gl;
      this.buffers = ["pos", "nor", "col"].map((key) => {
        const b = gl.createBuffer();
        gl.bindBuffer(gl.ARRAY_BUFFER, b);
        gl.bufferData(gl.ARRAY_BUFFER, this.mesh[key], gl.STATIC_DRAW);
        return b;
      });
      this.draw();
    }

    draw() {
      const { gl, canvas, mesh } = this;
      if (!mesh) return;
      const width = canvas.clientWidth || canvas.width, height = canvas.clientHeight || canvas.height;
      if (canvas.width !== width || canvas.height !== height) { canvas.width = width; canvas.height = height; }
      gl.viewport(0, 0, canvas.width, canvas.height);
      gl.clearColor(0.96, 0.96, 0.95, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.useProgram(this.program);
      const d = (mesh.radius / Math.sin(Math.PI / 8)) * 1.1 * this.zoom;
      const eye = [
        mesh.centre[0] + d * Math.cos(this.pitch) * Math.sin(this.yaw),
        mesh.centre[1] + d * Math.sin(this.pitch),
        mesh.centre[2] + d * Math.cos(this.pitch) * Math.cos(this.yaw),
      ];
      const vp = viewProjection(eye, mesh.centre, canvas.width / canvas.height, d / 50, d * 3);
      gl.uniformMatrix4fv(gl.getUniformLocation(this.program, "mvp"), false, vp.matrix);
      gl.uniform3fv(gl.getUniformLocation(this.program, "light"), vp.forward);
      ["position", "normal", "colour"].forEach((name, i) => {
        const at = gl.getAttribLocation(this.program, name);
        gl.bindBuffer(gl.ARRAY_BUFFER, this.buffers[i]);
        gl.enableVertexAttribArray(at);
        gl.vertexAttribPointer(at, 3, gl.FLOAT, false, 0, 0);
      });
      gl.drawArrays(gl.TRIANGLES, 0, mesh.count);
      // Reading the frame back stalls the GPU: not on every move of a drag.
      if (!this.dragging) canvas.dataset.colours = String(this.colours());
    }

    // How many distinct colours (to 4 bits a channel) the last frame has.
    colours() {
      const { gl, canvas } = this;
      const px = new Uint8Array(canvas.width * canvas.height * 4);
      gl.readPixels(0, 0, canvas.width, canvas.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
      const seen = new Set();
      for (let i = 0; i < px.length; i += 16) seen.add((px[i] >> 4) << 8 | (px[i + 1] >> 4) << 4 | px[i + 2] >> 4);
      return seen.size;
    }

    listen() {
      const canvas = this.canvas;
      let last = null;
      canvas.addEventListener("pointerdown", (e) => {
        last = [e.clientX, e.clientY];
        this.dragging = true;
        canvas.setPointerCapture(e.pointerId);
      });
      canvas.addEventListener("pointerup", () => {
        last = null;
        this.dragging = false;
        this.draw();
      });
      canvas.addEventListener("pointermove", (e) => {
        if (!last) return;
        this.turn(e.clientX - last[0], e.clientY - last[1]);
        last = [e.clientX, e.clientY];
      });
      canvas.addEventListener("wheel", (e) => {
        e.preventDefault();
        this.zoomBy(Math.exp(e.deltaY * 0.001));
      }, { passive: false });
    }

    turn(dx, dy) {
      this.yaw -= dx * 0.01;
      this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch + dy * 0.01));
      this.draw();
    }

    zoomBy(factor) {
      this.zoom = Math.max(0.2, Math.min(5, this.zoom * factor));
      this.draw();
    }
  }

  window.ToolViewer = ToolViewer;
})();
