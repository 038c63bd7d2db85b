// The developed orthophoto: 256 px tiles of level z (2^z ortho pixels per
// tile pixel) drawn on a canvas; clicking measures through the server.
//
// Coordinates: the view shows ortho point (u, v) at screen
// ((u - x0) * s, (v - y0) * s), u and v continuous with pixel col's square
// spanning [col, col + 1); a click at screen (X, Y) is the pixel
// (row, col) = (y0 + Y / s - 0.5, x0 + X / s - 0.5): pixel centres are
// integers, as in the ortho sidecar and `measure`'s pixel files.
import { api, url, listAnnotations } from "./app.js";

const TOOLS_NEED = { point: 1, length: 2, crack: 2, square: 4 };

export class OrthoView {
  constructor(canvas, run, state) {
    this.c = canvas;
    this.ctx = canvas.getContext("2d");
    this.run = run;
    this.state = state;
    this.tiles = new Map();
    this.tool = "pan";
    this.picks = [];
    this.block = null;
    this.loaded = 0; // tiles drawn since the last view change (the test's signal)
    canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("dblclick", () => this.finish());
    addEventListener("keydown", (e) => {
      if (!canvas.offsetParent) return;
      if (e.key === "Enter") this.finish();
      if (e.key === "Escape") this.clear();
    });
    for (const b of document.querySelectorAll("[data-tool]")) b.onclick = () => this.setTool(b.dataset.tool);
    document.getElementById("finish").onclick = () => this.finish();
    document.getElementById("clear").onclick = () => this.clear();
  }

  setTool(t) {
    this.tool = t;
    for (const b of document.querySelectorAll("[data-tool]")) b.classList.toggle("on", b.dataset.tool === t);
    document.getElementById("annotate-form").hidden = t !== "annotate";
    this.clear();
  }

  setBlock(k) {
    this.block = this.run.blocks.find((b) => b.block === k);
    const o = this.block.ortho;
    // fit the whole orthophoto
    this.s = Math.min(this.c.width / o.width_px, this.c.height / o.height_px);
    this.x0 = 0;
    this.y0 = 0;
    this.clear();
  }

  /** Show ortho point (x0, y0) at the canvas' top left at s screen px per ortho px. */
  setView(x0, y0, s) {
    this.x0 = x0;
    this.y0 = y0;
    this.s = s;
    this.draw();
  }

  level() {
    const top = this.block.ortho.top_level;
    return Math.max(0, Math.min(top, Math.floor(Math.log2(1 / this.s) + 1e-9)));
  }

  pixelAt(X, Y) {
    return [this.y0 + Y / this.s - 0.5, this.x0 + X / this.s - 0.5];
  }

  tile(z, x, y) {
    const key = `${this.block.block}/${z}/${x}/${y}`;
    let t = this.tiles.get(key);
    if (!t) {
      t = new Image();
      t.onload = () => { this.loaded++; this.draw(); };
      t.src = url(`/api/blocks/${this.block.block}/tiles/${z}/${x}/${y}.png`);
      this.tiles.set(key, t);
    }
    return t;
  }

  draw() {
    if (!this.block || !this.c.offsetParent) return;
    const { ctx, c } = this;
    const o = this.block.ortho;
    ctx.fillStyle = "#111";
    ctx.fillRect(0, 0, c.width, c.height);
    ctx.imageSmoothingEnabled = this.s < 1;
    const z = this.level();
    const side = 256 * 2 ** z;
    const nx = Math.ceil(o.width_px / side), ny = Math.ceil(o.height_px / side);
    const [tx0, tx1] = [Math.max(0, Math.floor(this.x0 / side)), Math.min(nx - 1, Math.floor((this.x0 + c.width / this.s) / side))];
    const [ty0, ty1] = [Math.max(0, Math.floor(this.y0 / side)), Math.min(ny - 1, Math.floor((this.y0 + c.height / this.s) / side))];
    let shown = 0, wanted = 0;
    for (let ty = ty0; ty <= ty1; ty++) {
      for (let tx = tx0; tx <= tx1; tx++) {
        wanted++;
        const img = this.tile(z, tx, ty);
        if (img.complete && img.naturalWidth) {
          ctx.drawImage(img, (tx * side - this.x0) * this.s, (ty * side - this.y0) * this.s, side * this.s, side * this.s);
          shown++;
        }
      }
    }
    this.c.dataset.level = z;
    this.c.dataset.tilesShown = shown;
    this.c.dataset.tilesWanted = wanted;
    this.overlay();
    const mm = (1 / this.s) * o.resolution_m * 1e3;
    document.getElementById("ortho-status").textContent = `level ${z}, ${mm.toFixed(2)} mm per screen px, tiles ${shown}/${wanted}`;
  }

  toScreen(p) {
    return [(p[1] + 0.5 - this.x0) * this.s, (p[0] + 0.5 - this.y0) * this.s];
  }

  overlay() {
    const ctx = this.ctx;
    const line = (pix, colour, close) => {
      if (!pix.length) return;
      ctx.strokeStyle = colour;
      ctx.fillStyle = colour;
      ctx.lineWidth = 2;
      ctx.beginPath();
      pix.forEach((p, i) => { const [X, Y] = this.toScreen(p); i ? ctx.lineTo(X, Y) : ctx.moveTo(X, Y); });
      if (close) ctx.closePath();
      ctx.stroke();
      for (const p of pix) { const [X, Y] = this.toScreen(p); ctx.fillRect(X - 3, Y - 3, 6, 6); }
    };
    for (const f of this.state.annotations || []) {
      if (f.properties.block === this.block.block) line(f.properties.pixels, "#29b6f6", false);
    }
    line(this.picks, "#ffb300", this.tool === "square");
  }

  wheel(e) {
    e.preventDefault();
    const f = Math.exp(-e.deltaY * 0.0015);
    const [u, v] = [this.x0 + e.offsetX / this.s, this.y0 + e.offsetY / this.s];
    this.s = Math.min(16, Math.max(1 / 2 ** (this.block.ortho.top_level + 1), this.s * f));
    this.x0 = u - e.offsetX / this.s;
    this.y0 = v - e.offsetY / this.s;
    this.draw();
  }

  down(e) {
    this.drag = { X: e.offsetX, Y: e.offsetY, x0: this.x0, y0: this.y0, moved: false };
    this.c.setPointerCapture(e.pointerId);
  }

  move(e) {
    if (!this.drag) return;
    const [dx, dy] = [e.offsetX - this.drag.X, e.offsetY - this.drag.Y];
    if (Math.abs(dx) + Math.abs(dy) > 3) this.drag.moved = true;
    if (this.drag.moved) {
      this.x0 = this.drag.x0 - dx / this.s;
      this.y0 = this.drag.y0 - dy / this.s;
      this.draw();
    }
  }

  up(e) {
    const d = this.drag;
    this.drag = null;
    if (!d || d.moved || this.tool === "pan") return;
    this.picks.push(this.pixelAt(e.offsetX, e.offsetY));
    this.draw();
    if (this.tool === "point" || (this.tool === "square" && this.picks.length === 4)) this.finish();
    else if (this.tool === "annotate" && document.getElementById("ann-shape").value === "point") this.finish();
  }

  clear() {
    this.picks = [];
    this.draw();
  }

  async finish() {
    const picks = this.picks;
    if (!picks.length || this.tool === "pan") return;
    const out = document.getElementById("result");
    try {
      if (this.tool === "annotate") {
        const f = await api("/api/annotations", {
          method: "POST",
          headers: { "Content-Type": "application/json" },
          body: JSON.stringify({
            block: this.block.block, shape: document.getElementById("ann-shape").value, pixels: picks,
            class: document.getElementById("ann-class").value, note: document.getElementById("ann-note").value,
          }),
        });
        out.textContent = `annotation ${f.id} saved (${f.properties.class}, ${f.geometry.type})`;
        this.picks = [];
        await listAnnotations();
        this.draw();
        return;
      }
      if (picks.length < TOOLS_NEED[this.tool]) return;
      const m = await api(`/api/blocks/${this.block.block}/measure`, {
        method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ kind: this.tool, pixels: picks }),
      });
      this.state.lastMeasure = m;
      out.replaceChildren(render(this.tool, m));
      out.dataset.lengthM = m.length_m;
      this.picks = [];
      this.draw();
    } catch (e) {
      out.innerHTML = "";
      const p = document.createElement("p");
      p.className = "err";
      p.textContent = e.message;
      out.append(p);
    }
  }
}

const mm = (m) => (m * 1e3).toFixed(2);
const sig = (s) => (s == null ? "" : ` ± ${mm(s)} mm`);

/** The measurement as text, with the calibration's uncertainty beside it. */
function render(tool, m) {
  const d = document.createElement("div");
  const add = (text, cls) => { const p = document.createElement("p"); p.textContent = text; if (cls) p.className = cls; d.append(p); };
  for (const p of m.points) {
    add(`row ${p.pixel[0].toFixed(2)}, col ${p.pixel[1].toFixed(2)}: x ${p.world[0].toFixed(4)}, y ${p.world[1].toFixed(4)}, z ${p.world[2].toFixed(4)} m; chainage ${p.chainage_m.toFixed(4)} m, arc ${p.arc_m.toFixed(4)} m` + (p.image ? ` (${p.image}${sig(p.sigma_m)})` : ""));
  }
  if (tool !== "point") add(`length ${mm(m.length_m)} mm${sig(m.length_sigma_m)} (calibration, ends independent)`, "length");
  if (m.widths) {
    const w = m.widths;
    add(`width ${w.mean_m == null ? "none" : mm(w.mean_m)} mm (std ${w.std_m == null ? "-" : mm(w.std_m)}, footprint ${w.footprint_m == null ? "-" : mm(w.footprint_m)} mm; below ~2 footprints the width is the resolution)`);
    add("per vertex: " + w.vertices.map((v) => (v.width_m == null ? (v.note || "-") : mm(v.width_m))).join(", ") + " mm");
  }
  if (m.square) {
    const [s, dg] = m.square;
    add(`sides ${s.map(mm).join(", ")} mm; diagonals ${dg.map(mm).join(", ")} mm (a 200 mm square: diagonals 282.84 mm)`);
  }
  return d;
}
