// The block's stitched cloud in WebGL: the server decimates it to the
// chosen point budget (the level of detail); drag to orbit, wheel to zoom.
import { url } from "./app.js";

const VS = `attribute vec3 p; attribute float i; uniform mat4 m; uniform float size; varying float g;
void main() { gl_Position = m * vec4(p, 1.0); gl_PointSize = size; g = i; }`;
const FS = `precision mediump float; varying float g; void main() { gl_FragColor = vec4(vec3(0.15 + 0.85 * g), 1.0); }`;

function mul(a, b) {
  const r = new Float32Array(16);
  for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) {
    let s = 0;
    for (let k = 0; k < 4; k++) s += a[k * 4 + j] * b[i * 4 + k];
    r[i * 4 + j] = s;
  }
  return r;
}

export class CloudView {
  constructor(canvas) {
    this.c = canvas;
    this.gl = canvas.getContext("webgl", { antialias: false });
    this.yaw = 0.6; this.pitch = 0.4; this.dist = 30;
    this.key = null;
    if (!this.gl) return;
    const gl = this.gl;
    const sh = (type, src) => { const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s); return s; };
    this.prog = gl.createProgram();
    gl.attachShader(this.prog, sh(gl.VERTEX_SHADER, VS));
    gl.attachShader(this.prog, sh(gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(this.prog);
    this.buf = gl.createBuffer();
    canvas.addEventListener("pointerdown", (e) => { this.drag = [e.offsetX, e.offsetY, this.yaw, this.pitch]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointermove", (e) => {
      if (!this.drag) return;
      this.yaw = this.drag[2] + (e.offsetX - this.drag[0]) * 0.01;
      this.pitch = Math.max(-1.5, Math.min(1.5, this.drag[3] + (e.offsetY - this.drag[1]) * 0.01));
      this.draw();
    });
    canvas.addEventListener("pointerup", () => { this.drag = null; });
    canvas.addEventListener("wheel", (e) => { e.preventDefault(); this.dist *= Math.exp(e.deltaY * 0.001); this.draw(); }, { passive: false });
  }

  async show(block, points) {
    const st = document.getElementById("cloud-status");
    if (!this.gl) { st.textContent = "no WebGL in this browser"; return; }
    const key = `${block}/${points}`;
    if (key === this.key) { this.draw(); return; }
    st.textContent = "loading ...";
    const r = await fetch(url(`/api/blocks/${block}/cloud?points=${points}`));
    if (!r.ok) { st.textContent = `no cloud (${r.status})`; return; }
    const data = new Float32Array(await r.arrayBuffer());
    this.n = data.length / 4;
    // centre on the points' mean
    const c = [0, 0, 0];
    for (let k = 0; k < this.n; k++) for (let d = 0; d < 3; d++) c[d] += data[4 * k + d] / this.n;
    let radius = 0;
    for (let k = 0; k < this.n; k++) for (let d = 0; d < 3; d++) { data[4 * k + d] -= c[d]; radius = Math.max(radius, Math.abs(data[4 * k + d])); }
    this.dist = 2.2 * radius;
    const gl = this.gl;
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    this.key = key;
    st.textContent = `${this.n} points`;
    this.draw();
  }

  draw() {
    const gl = this.gl;
    if (!gl || !this.n) return;
    gl.viewport(0, 0, this.c.width, this.c.height);
    gl.clearColor(0.05, 0.05, 0.07, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.useProgram(this.prog);
    const [cy, sy, cp, sp] = [Math.cos(this.yaw), Math.sin(this.yaw), Math.cos(this.pitch), Math.sin(this.pitch)];
    // world z up: rotate about z by yaw, tilt by pitch, push back by dist
    const rz = new Float32Array([cy, -sy, 0, 0, sy, cy, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    const rx = new Float32Array([1, 0, 0, 0, 0, sp, -cp, 0, 0, cp, sp, 0, 0, 0, -this.dist, 1]);
    const a = this.c.width / this.c.height, f = 1 / Math.tan(0.5), n = 0.1, far = 1000;
    const proj = new Float32Array([f / a, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + n) / (n - far), -1, 0, 0, (2 * far * n) / (n - far), 0]);
    const m = mul(proj, mul(rx, rz));
    gl.uniformMatrix4fv(gl.getUniformLocation(this.prog, "m"), false, m);
    gl.uniform1f(gl.getUniformLocation(this.prog, "size"), 1.5);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buf);
    const p = gl.getAttribLocation(this.prog, "p"), i = gl.getAttribLocation(this.prog, "i");
    gl.enableVertexAttribArray(p);
    gl.vertexAttribPointer(p, 3, gl.FLOAT, false, 16, 0);
    gl.enableVertexAttribArray(i);
    gl.vertexAttribPointer(i, 1, gl.FLOAT, false, 16, 12);
    gl.drawArrays(gl.POINTS, 0, this.n);
  }
}
