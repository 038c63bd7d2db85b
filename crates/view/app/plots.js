// Plan and long section of the axis (SVG), a section's fit over its LiDAR
// points (canvas), the accuracy table.
const NS = "http://www.w3.org/2000/svg";
function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.append(e);
  return e;
}

/** Map data (x, y) into a w x h box with margin, equal scales if `equal`. */
function fitter(xs, ys, w, h, equal) {
  const m = 30;
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  let sx = (w - 2 * m) / Math.max(x1 - x0, 1e-9), sy = (h - 2 * m) / Math.max(y1 - y0, 1e-9);
  if (equal) sx = sy = Math.min(sx, sy);
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  return (x, y) => [w / 2 + (x - cx) * sx, h / 2 - (y - cy) * sy];
}

function axisAt(run, c) {
  const pl = run.axis.polyline_world;
  for (let k = 1; k < pl.length; k++) {
    if (c <= pl[k][0] || k === pl.length - 1) {
      const t = (c - pl[k - 1][0]) / (pl[k][0] - pl[k - 1][0] || 1);
      return [1, 2, 3].map((d) => pl[k - 1][d] + t * (pl[k][d] - pl[k - 1][d]));
    }
  }
  return pl[0].slice(1);
}

export function drawPlan(svg, run) {
  svg.replaceChildren();
  if (!run.axis) return;
  const pl = run.axis.polyline_world;
  const f = fitter(pl.map((p) => p[1]), pl.map((p) => p[2]), 600, 300, true);
  el("polyline", { points: pl.map((p) => f(p[1], p[2]).join(",")).join(" "), fill: "none", stroke: "#90a4ae", "stroke-width": 6 }, svg);
  for (const b of run.blocks) {
    if (b.chainage_start_m == null) continue;
    const [a, e] = [axisAt(run, b.chainage_start_m), axisAt(run, b.chainage_end_m)];
    el("line", { x1: f(a[0], a[1])[0], y1: f(a[0], a[1])[1], x2: f(e[0], e[1])[0], y2: f(e[0], e[1])[1], stroke: b.block % 2 ? "#ef6c00" : "#1565c0", "stroke-width": 4 }, svg);
  }
  for (const s of run.sections) {
    const [x, y] = f(s.center_world[0], s.center_world[1]);
    el("circle", { cx: x, cy: y, r: 3, fill: "#c62828" }, svg).append(Object.assign(document.createElementNS(NS, "title"), { textContent: `block ${s.block} section ${s.section}: ${s.chainage_m.toFixed(2)} m` }));
  }
  el("text", { x: 8, y: 292, "font-size": 11 }, svg).textContent = "east-north, equal scales; blocks blue/orange, sections red";
}

export function drawLong(svg, run) {
  svg.replaceChildren();
  if (!run.axis) return;
  const pl = run.axis.polyline_world;
  const f = fitter(pl.map((p) => p[0]), pl.map((p) => p[3]).concat(run.sections.map((s) => s.center_world[2])), 600, 300, false);
  el("polyline", { points: pl.map((p) => f(p[0], p[3]).join(",")).join(" "), fill: "none", stroke: "#90a4ae", "stroke-width": 3 }, svg);
  for (const s of run.sections) {
    const [x, y] = f(s.chainage_m, s.center_world[2]);
    el("circle", { cx: x, cy: y, r: 3, fill: "#c62828" }, svg);
  }
  const zs = pl.map((p) => p[3]);
  el("text", { x: 8, y: 292, "font-size": 11 }, svg).textContent = `chainage ${pl[0][0].toFixed(1)} - ${pl[pl.length - 1][0].toFixed(1)} m; axis height ${Math.min(...zs).toFixed(3)} - ${Math.max(...zs).toFixed(3)} m (exaggerated)`;
}

/** A section: the LiDAR points of its slice, its ellipse, the measured curve. */
export function drawSection(canvas, s) {
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const e = s.ellipse;
  const ell = [];
  for (let k = 0; k <= 360; k++) {
    const t = (k / 360) * 2 * Math.PI, [c, si] = [Math.cos(e.phi_rad), Math.sin(e.phi_rad)];
    const [x, y] = [e.a_m * Math.cos(t), e.b_m * Math.sin(t)];
    ell.push([e.x0_m + c * x - si * y, e.y0_m + si * x + c * y]);
  }
  const all = s.points_m.concat(ell);
  const f = fitter(all.map((p) => p[0]), all.map((p) => p[1]), canvas.width, canvas.height, true);
  ctx.fillStyle = "rgba(40,40,40,0.5)";
  for (const p of s.points_m) { const [X, Y] = f(p[0], p[1]); ctx.fillRect(X - 0.75, Y - 0.75, 1.5, 1.5); }
  const path = (pts, colour) => {
    ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.beginPath();
    pts.forEach((p, k) => { const [X, Y] = f(p[0], p[1]); k ? ctx.lineTo(X, Y) : ctx.moveTo(X, Y); });
    ctx.stroke();
  };
  path(ell, "#c62828");
  if (s.curve_m) path(s.curve_m, "#1565c0");
  ctx.fillStyle = "#222";
  ctx.fillText(`block ${s.block} section ${s.section}, chainage ${s.chainage_m.toFixed(2)} m: a ${e.a_m.toFixed(4)} m, b ${e.b_m.toFixed(4)} m (red: the fit; blue: the measured curve)`, 10, 16);
}

export function accuracyTable(run) {
  const t = document.createElement("table");
  const row = (cells, head) => {
    const tr = document.createElement("tr");
    for (const c of cells) { const td = document.createElement(head ? "th" : "td"); td.textContent = c; tr.append(td); }
    t.append(tr);
  };
  const mm = (v) => (v == null ? "-" : (v * 1e3).toFixed(1));
  row(["what", "item", "figure", "value (mm)"], true);
  for (const i of run.images) {
    row(["calibration", i.id, "control RMSE", mm(i.rmse_m)]);
    row(["calibration", i.id, "check RMSE (the uncertainty shown with measurements)", mm(i.check_rmse_m)]);
  }
  const rms = run.sections.map((s) => s.rms_m).sort((a, b) => a - b);
  if (rms.length) row(["profile", `${rms.length} sections`, "fit rms, median / max", `${mm(rms[rms.length >> 1])} / ${mm(rms[rms.length - 1])}`]);
  for (const b of run.blocks) {
    if (!b.compare) continue;
    row(["compare", `block ${b.block}`, "C2C median / p95 |d|", `${mm(b.compare.c2c.median_m)} / ${mm(b.compare.c2c.p95_abs_m)}`]);
    row(["compare", `block ${b.block}`, "M3C2 median / p95 |d|", `${mm(b.compare.m3c2.median_m)} / ${mm(b.compare.m3c2.p95_abs_m)}`]);
  }
  return t;
}
