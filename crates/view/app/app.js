// tunnelrecon view: the app's entry. Plain ES modules, no build step.
import { OrthoView } from "./ortho.js";
import { CloudView } from "./cloud.js";
import { drawPlan, drawLong, drawSection, accuracyTable } from "./plots.js";

const token = new URLSearchParams(location.search).get("token");
/** An API URL with the token, if the server has one. */
export function url(path) {
  if (!token) return path;
  return path + (path.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token);
}
/** fetch + JSON, throwing the server's error message. */
export async function api(path, opts = {}) {
  const r = await fetch(url(path), opts);
  const text = await r.text();
  const body = text ? JSON.parse(text) : null;
  if (!r.ok) throw new Error((body && body.error) || r.statusText);
  return body;
}

const state = { run: null, ortho: null, cloud: null };
window.tr = state; // the browser test's handle

function tab(name) {
  for (const b of document.querySelectorAll("#tabs button")) b.classList.toggle("on", b.dataset.tab === name);
  for (const s of document.querySelectorAll(".tab")) s.classList.toggle("on", s.id === name);
  if (name === "ortho") state.ortho.draw();
  if (name === "cloud") state.cloud.show(+document.getElementById("cloud-block").value, +document.getElementById("cloud-lod").value);
  if (name === "sections") showSection();
  if (name === "annotations") listAnnotations();
}
state.tab = tab;

async function showSection() {
  const i = +document.getElementById("section-pick").value;
  const st = document.getElementById("section-status");
  st.textContent = "reading the LiDAR points ...";
  try {
    const s = await api(`/api/sections/${i}`);
    drawSection(document.getElementById("section-canvas"), s);
    st.textContent = `${s.points_m.length} points in the slice ${s.slice_m.map((v) => v.toFixed(2)).join(" - ")} m; rms ${(s.ellipse.rms_m * 1e3).toFixed(1)} mm`;
  } catch (e) {
    st.textContent = e.message;
  }
}

export async function listAnnotations() {
  const rec = await api("/api/annotations");
  state.annotations = rec.features;
  const tb = document.querySelector("#ann-table tbody");
  tb.replaceChildren();
  for (const f of rec.features) {
    const tr = document.createElement("tr");
    const p = f.properties;
    const c = p.chainage_m;
    for (const v of [f.id, p.class, p.note, p.block, f.geometry.type, p.length_m == null ? "" : p.length_m.toFixed(4),
      `${Math.min(...c).toFixed(3)} - ${Math.max(...c).toFixed(3)}`]) {
      const td = document.createElement("td");
      td.textContent = v;
      tr.append(td);
    }
    const del = document.createElement("button");
    del.textContent = "delete";
    del.onclick = async () => { await api(`/api/annotations/${f.id}`, { method: "DELETE" }); listAnnotations(); state.ortho.draw(); };
    const td = document.createElement("td");
    td.append(del);
    tr.append(td);
    tb.append(tr);
  }
  return rec.features;
}
state.listAnnotations = listAnnotations;

async function main() {
  const run = await api("/api/run");
  state.run = run;
  document.getElementById("run-name").textContent = `${run.name} (${run.model} lining, ${(run.length_m || 0).toFixed(1)} m)`;
  drawPlan(document.getElementById("plan"), run);
  drawLong(document.getElementById("long"), run);
  document.getElementById("accuracy").replaceChildren(accuracyTable(run));
  const orthoBlocks = run.blocks.filter((b) => b.ortho);
  for (const [id, list] of [["ortho-block", orthoBlocks], ["cloud-block", run.blocks.filter((b) => b.cloud)]]) {
    const sel = document.getElementById(id);
    for (const b of list) sel.append(new Option(`block ${b.block}`, b.block));
  }
  const sp = document.getElementById("section-pick");
  for (const s of run.sections) sp.append(new Option(`block ${s.block} section ${s.section} (${s.chainage_m.toFixed(2)} m)`, s.index));
  sp.onchange = showSection;
  document.getElementById("csv-link").href = url("/api/annotations.csv");
  state.ortho = new OrthoView(document.getElementById("ortho-canvas"), run, state);
  state.cloud = new CloudView(document.getElementById("cloud-canvas"));
  document.getElementById("ortho-block").onchange = (e) => state.ortho.setBlock(+e.target.value);
  document.getElementById("cloud-block").onchange = () => tab("cloud");
  document.getElementById("cloud-lod").onchange = () => tab("cloud");
  for (const b of document.querySelectorAll("#tabs button")) b.onclick = () => tab(b.dataset.tab);
  await listAnnotations();
  if (orthoBlocks.length) state.ortho.setBlock(orthoBlocks[0].block);
  document.body.dataset.ready = "1";
}
main().catch((e) => {
  document.body.dataset.ready = "error";
  document.getElementById("run-name").textContent = "error: " + e.message;
});
