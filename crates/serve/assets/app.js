// The workbench front end. It draws and sends edits; everything it shows (contours, snapping,
// splines, axis, measurements, surfaces) comes from the server, which calls the library.
"use strict";

const $ = id => document.getElementById(id);
const COLOURS = { globe_outer: "#ffd54f", globe_inner: "#4fc3f7", lens: "#ff8a65", iris: "#ba68c8", ciliary_body: "#81c784" };
const colourOf = name => COLOURS[name] || "#e0e0e0";

const S = {
  id: null, info: null, img: null, view: { s: 1, x: 0, y: 0 },
  contours: {}, cuts: {}, live: null, overlay: null, drag: null, poly: [], preview: null,
  frames: 0, firstFrameAt: null, lastDone: null, viewer: null, tissueColours: {},
  lastEdit: null, ws: null, running: false, mesh: null, sim: null, simViewer: null, simDrag: null,
  // Undo and redo: the editable spec (structures, model spec, feature points) as JSON text,
  // before each edit; `spec` is the current one, `specSync` its pending refresh.
  undo: [], redo: [], spec: null, specSync: null,
  channelImg: null, scaleBar: null, hover: null,
};
window.__wb = S; // for the end-to-end test

// Errors stay until the next edit or segmentation succeeds: then they are out of date.
function clearErrors() { for (const d of [...$("messages").querySelectorAll(".err")]) d.remove(); }
function msg(text, cls) {
  const d = document.createElement("div"); d.textContent = text; if (cls) d.className = cls;
  $("messages").prepend(d);
  while ($("messages").children.length > 8) $("messages").lastChild.remove();
}

async function api(method, path, body, opts = {}) {
  const init = { method, headers: {} };
  // The server takes state changes only as JSON (a cross-site form cannot send that type).
  if (body !== undefined || method === "POST" || method === "PUT") init.headers["content-type"] = "application/json";
  if (body !== undefined) init.body = JSON.stringify(body);
  const r = await fetch(path, init);
  if (!r.ok) {
    let m = r.status + " " + r.statusText;
    try { m = (await r.json()).error || m; } catch (_) { }
    msg(m, "err"); const err = new Error(m); err.status = r.status; throw err;
  }
  if (opts.raw) return r;
  const t = r.headers.get("content-type") || "";
  return t.includes("json") ? r.json() : r.text();
}
const sp = p => `/api/sessions/${S.id}${p}`;

// ---------- sessions ----------
async function openSession(body) {
  const info = await api("POST", "/api/sessions", body);
  await adopt(info);
}
async function adopt(info) {
  if (S.ws) { S.ws.close(); S.ws = null; }
  Object.assign(S, { id: info.id, info, contours: {}, cuts: {}, live: null, overlay: null, poly: [], img: null,
    undo: [], redo: [], spec: null, specSync: null, channelImg: null, scaleBar: null, hover: null });
  $("view-channel").value = ""; updateUndo();
  clearMesh(""); stopSimView();
  // The session's own address: a reload (or a bookmark while the server runs) reopens it.
  history.replaceState(null, "", `#/session/${info.id}`);
  $("session-label").textContent = `session ${info.id.slice(0, 8)}… ${describeOrigin(info.origin)}`;
  for (const [a, f] of [["dl-model", "model.json"], ["dl-report", "report.html"], ["dl-spec", "spec.toml"], ["dl-features", "features.json"]]) $(a).href = sp("/" + f);
  refreshStructures();
  if (info.image) {
    const im = new Image();
    im.src = sp("/image");
    await im.decode();
    S.img = im; fit();
    connectWs();
  } else { S.img = null; draw(); connectWs(); }
  if (!info.model && info.segmented) {
    takeSegmentation(await api("GET", sp("/segmentation")));
    draw();
  }
  S.specSync = syncSpec();
  await S.specSync;
  if (info.model) await refreshModel();
  else clearModelView();
}
// A segmentation's contours and wall cuts (GET …/segmentation, or a spec reply's).
function takeSegmentation(seg) {
  for (const st of seg.structures) { S.contours[st.name] = st.contours; S.cuts[st.name] = st.wall_cuts || []; }
}
function clearModelView() {
  $("measurements").querySelector("tbody").innerHTML = ""; $("dl-surfaces").textContent = ""; $("measurements-scale").textContent = "";
  S.viewer && S.viewer.setSurfaces([], {});
}

// ---------- undo and redo (the whole editable spec, restored by PUT …/spec) ----------
async function syncSpec() {
  try {
    const s = await api("GET", sp("/spec"));
    S.spec = { segment: s.segment, model_spec: s.model_spec, features: s.features, segmentation_revision: s.segmentation_revision };
  } catch (_) { S.spec = null; }
  showScaleForm(); syncStructureForm();
}
function updateUndo() { $("btn-undo").disabled = !S.undo.length; $("btn-redo").disabled = !S.redo.length; }
// Runs one edit; when it succeeds, the state before it can be restored by Undo.
async function edit(fn) {
  await S.specSync;
  const before = S.spec ? JSON.stringify(S.spec) : null;
  const r = await fn();
  clearErrors();
  if (before) { S.undo.push(before); if (S.undo.length > 200) S.undo.shift(); S.redo = []; }
  S.specSync = syncSpec(); updateUndo();
  return r;
}
// An answer of PUT …/spec: the structures, then the model as after any edit.
async function applySpecReply(r, t0) {
  S.info = Object.assign(r.summary, { id: S.id }); refreshStructures();
  // An undone or redone hand edit (or segmentation) brings its contours back.
  if (r.segmentation) { S.contours = {}; S.cuts = {}; takeSegmentation(r.segmentation); }
  if (r.measurements) await applyEdit(r, t0);
  else { S.overlay = r.overlay; S.errorAt = []; clearModelView(); draw(); }
}
async function putSpec(spec) {
  const t0 = performance.now();
  const r = await edit(() => api("PUT", sp("/spec"), spec));
  await applySpecReply(r, t0);
}
async function undoRedo(from, to) {
  await S.specSync;
  if (!from.length || !S.spec || S.running) return;
  const target = from.pop(), current = JSON.stringify(S.spec), t0 = performance.now();
  let r;
  try { r = await api("PUT", sp("/spec"), JSON.parse(target)); } catch (_) { from.push(target); updateUndo(); return; }
  to.push(current); updateUndo();
  S.specSync = syncSpec();
  await applySpecReply(r, t0);
  await S.specSync;
}
const undo = () => undoRedo(S.undo, S.redo), redo = () => undoRedo(S.redo, S.undo);

// ---------- scale ([scale] of the model spec) ----------
const SCALE_FIELD = { circumference: "circumference_mm", axial_length: "axial_length_mm", vertical_diameter: "diameter_mm", px_per_mm: "px_per_mm" };
function showScaleForm() {
  const sc = S.spec && S.spec.model_spec.scale; if (!sc) return;
  $("scale-method").value = sc.method;
  $("scale-value").value = sc[SCALE_FIELD[sc.method]] ?? "";
  $("scale-unit").textContent = sc.method === "px_per_mm" ? "px/mm" : "mm";
}
async function setScale(method, value) {
  if (!S.spec) return;
  if (!(value > 0) || !Number.isFinite(value)) { msg("the scale needs a positive number", "err"); return; }
  const spec = JSON.parse(JSON.stringify(S.spec));
  spec.model_spec.scale.method = method;
  spec.model_spec.scale[SCALE_FIELD[method]] = value;
  // The slide's own scale is also the segmentation's (the parameters given in mm).
  if (method === "px_per_mm" && spec.segment) spec.segment.px_per_mm = value;
  await putSpec(spec);
}
// Which scale the model's millimetres come from, and whether the slide's own disagrees.
function describeScale(sc) {
  if (!sc) return "";
  const f = `${sc.px_per_mm.toFixed(3)} px/mm`;
  const what = { circumference: "the equatorial circumference", axial_length: "the axial length", vertical_diameter: "the equatorial diameter" }[sc.method];
  let t = what ? `scale ${f}, from ${what} taken as ${Number(sc.reference_mm.toFixed(3))} mm (${sc.measured_px.toFixed(1)} px on the slide)` : `scale ${f}, as given`;
  const own = S.spec && S.spec.segment && S.spec.segment.px_per_mm;
  if (own && Math.abs(own / sc.px_per_mm - 1) > 0.01) t += `; the slide's own scale is ${own} px/mm: choose "pixels per mm" to use it`;
  return t;
}
function describeOrigin(o) {
  if (!o) return "";
  if (o.kind === "phantom") return `phantom seed ${o.seed} (${o.style}, ${o.px_per_mm} px/mm${o.init === "oracle" ? ", oracle spec: inset true outlines" : ""})`;
  if (o.kind === "schematic") return `${o.eye} schematic eye`;
  return o.path || o.name || o.kind;
}
async function refreshInfo() { S.info = await api("GET", sp("")); S.info.id = S.id; refreshStructures(); }

function refreshStructures() {
  const sel = $("structure"), cur = sel.value;
  sel.innerHTML = "";
  for (const st of (S.info.structures || [])) {
    const o = document.createElement("option"); o.value = o.textContent = st.name; sel.appendChild(o);
  }
  if ([...sel.options].some(o => o.value === cur)) sel.value = cur;
  syncStructureForm(); draw();
}
function currentStructure() { return (S.info.structures || []).find(s => s.name === $("structure").value); }
function specStructure(name) { return S.spec && S.spec.segment && S.spec.segment.structure.find(s => s.name === name); }
function syncStructureForm() {
  const st = currentStructure();
  if (st && st.evolve) document.querySelector(`input[name=evolve][value=${st.evolve}]`).checked = true;
  renderParams(st ? st.params : {});
  const full = st && specStructure(st.name);
  $("contains").value = full && full.contains ? full.contains.join(", ") : "";
}

let PARAMS = [];
// The structures whose drawn start snaps to the proposal it touches (a click in the vitreous,
// a stroke along the iris or the ciliary body), as the rough bench starts do; a lens grows
// from a click to its edge alone.
const SNAPPING = ["globe_inner", "iris", "ciliary_body"];
function renderParams(values) {
  const box = $("params"); box.innerHTML = "";
  for (const p of PARAMS) {
    const l = document.createElement("label");
    const v = values[p.key];
    l.innerHTML = `<span title="${p.doc}">${p.key}</span><input data-key="${p.key}" placeholder="${p.default ?? ""}" value="${v ?? ""}"><span class="muted">${p.unit}</span>`;
    box.appendChild(l);
  }
}
function readParams() {
  const out = {};
  for (const inp of $("params").querySelectorAll("input")) {
    const v = inp.value.trim(); if (!v) continue;
    const k = inp.dataset.key;
    out[k] = (k === "channel") ? v : Number(v);
  }
  return out;
}

async function putStructure(name, init, evolve, params, snap) {
  S.info = Object.assign(await edit(() => api("PUT", sp(`/structures/${encodeURIComponent(name)}`), { init, evolve, params, snap: !!snap })), { id: S.id });
  refreshStructures(); $("structure").value = name; syncStructureForm(); draw();
}
async function addShape(shape) {
  let name = $("new-structure").value.trim() || $("structure").value;
  if (!name) { msg("name the structure first (e.g. globe_outer)", "err"); return; }
  const evolve = document.querySelector("input[name=evolve]:checked").value;
  const st = (S.info.structures || []).find(s => s.name === name);
  const init = ($("union").checked && st) ? st.init.concat([shape]) : [shape];
  const snap = $("snap").checked && evolve === "grow" && SNAPPING.includes(name) && !init.includes("auto");
  await putStructure(name, init, evolve, st ? st.params : {}, snap);
  $("new-structure").value = "";
}

// ---------- segmentation stream ----------
function connectWs() {
  if (S.ws && S.ws.readyState <= 1) return wsOpen(S.ws);
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${proto}://${location.host}${sp("/ws")}`);
  S.ws = ws;
  ws.onmessage = ev => onEvent(JSON.parse(ev.data));
  return wsOpen(ws);
}
function wsOpen(ws) { return ws.readyState === 1 ? Promise.resolve() : new Promise(r => ws.addEventListener("open", r, { once: true })); }
function setRunning(r) { S.running = r; $("btn-segment").disabled = r; $("btn-stop").disabled = !r; }
function onEvent(e) {
  if (e.type === "sim_frame") { simFrame(e); return; }
  if (e.type === "sim_error") { msg(e.error, "err"); return; }
  if (e.type === "started") {
    S.live = { structure: e.structure, contours: [] };
    S.total = e.total; S.index = e.index;
    progress(e.index / e.total, `${e.structure}: started`);
  } else if (e.type === "frame") {
    S.frames++; if (!S.firstFrameAt) S.firstFrameAt = performance.now();
    S.live = { structure: e.structure, contours: e.contours };
    const f = (e.index + Math.min(1, e.iteration / Math.max(1, e.max_iterations))) / (S.total || 1);
    progress(f, `${e.structure}: level ${e.level}, iteration ${e.iteration}/${e.max_iterations}`);
    draw();
  } else if (e.type === "finished") {
    S.contours[e.structure] = e.contours; S.cuts[e.structure] = e.wall_cuts || []; S.live = null;
    progress((e.index + 1) / (S.total || 1), `${e.structure}: ${e.iterations} iterations, ${e.stopped_by}`);
    for (const w of e.warnings || []) msg(w, "warn");
    draw();
  } else if (e.type === "refined") {
    S.contours[e.structure] = e.contours;
    draw();
  } else if (e.type === "done") {
    S.lastDone = e; setRunning(false);
    progress(1, `done in ${e.seconds.toFixed(2)} s, ${e.frames} frames (${e.frames_per_second.toFixed(1)}/s)`);
    if (!e.model_error) clearErrors(); else msg(e.model_error, "err");
    S.errorAt = e.model_error_at || []; draw();
    S.specSync = syncSpec();
    refreshInfo().then(() => e.model && refreshModel());
  } else if (e.type === "stopped") {
    setRunning(false); progress(0, "stopped"); S.live = null; draw();
  } else if (e.type === "error") {
    setRunning(false); msg(e.error, "err"); progress(0, "failed");
  }
}
function progress(f, text) { $("progress").style.width = (100 * f).toFixed(1) + "%"; $("progress-text").textContent = text; }

// All structures, or (`only`) one again with the others' contours kept.
async function segment(only) {
  S.frames = 0; S.firstFrameAt = null; S.lastDone = null;
  if (only) { delete S.contours[only]; delete S.cuts[only]; } else { S.contours = {}; S.cuts = {}; }
  await connectWs();
  setRunning(true);
  try { await api("POST", sp("/segment"), only ? { structures: [only] } : undefined); } catch (_) { setRunning(false); }
}

// ---------- hand corrections of a segmented structure (brush, eraser, contour drag) ----------
const brushRadius = () => Math.max(0.5, Number($("brush-radius").value) || 8);
async function contourEdit(name, body) {
  const t0 = performance.now();
  let r;
  try { r = await edit(() => api("POST", sp(`/structures/${name}/contour`), body)); } catch (_) { draw(); return; }
  S.contours[name] = r.structure.contours;
  await applyEdit(r, t0);
}
// The structure the brush edits: the one selected, when it has been segmented.
function editableStructure() {
  const st = currentStructure();
  if (!st || !S.contours[st.name]) { msg("select a segmented structure to correct (Segment first)", "err"); return null; }
  return st.name;
}

// ---------- model ----------
async function refreshModel() {
  const [ov, meas] = await Promise.all([api("GET", sp("/overlay")), api("GET", sp("/measurements"))]);
  S.overlay = ov.overlay; S.errorAt = (ov.overlay && ov.overlay.model_error_at) || [];
  if (S.info.segmented && !Object.keys(S.contours).length) {
    takeSegmentation(await api("GET", sp("/segmentation")));
  }
  showMeasurements(meas);
  clearMesh(S.mesh ? "the model changed: mesh it again" : "");
  await refreshSurfaces();
  draw();
}
function showMeasurements(m) {
  S.scaleInfo = m.scale;
  $("measurements-scale").textContent = describeScale(m.scale); $("scale-text").textContent = describeScale(m.scale);
  const tb = $("measurements").querySelector("tbody"); tb.innerHTML = "";
  for (const r of m.measurements) {
    const tr = document.createElement("tr");
    const norms = r.norms.map(n => `${n[0]} ${n[1].toFixed(2)}`).join("; ");
    const range = r.range_mm ? `${r.range_mm[0]}–${r.range_mm[1]}` : "";
    const ok = r.within_range === null ? "" : (r.within_range ? "✓" : "✗");
    tr.innerHTML = `<td class="l" title="${r.definition}">${r.quantity}</td><td>${r.value_mm == null ? "—" : r.value_mm.toFixed(3)}</td><td class="small">${norms}</td><td>${range}</td><td class="${r.within_range === false ? "out" : "in"}">${ok}</td>`;
    tb.appendChild(tr);
  }
  S.tissueColours = {};
  for (const [n, t] of Object.entries(m.tissues)) S.tissueColours[n] = t.colour;
  // Each tissue's surface as `eyeforge build` writes it into surfaces/.
  const dl = $("dl-surfaces"); dl.textContent = "surfaces:";
  for (const n of Object.keys(m.tissues)) {
    const span = document.createElement("span"); span.textContent = " " + n + " ";
    for (const e of ["stl", "obj", "ply"]) {
      const a = document.createElement("a"); a.href = sp(`/surfaces/${n}.${e}`); a.download = `${n}.${e}`; a.textContent = e;
      span.append(a, " ");
    }
    dl.appendChild(span);
  }
}
// Fetches and draws the model's surfaces; returns where the time went (ms): the request until
// its bytes are in, parsing, and the upload and draw until the GPU has finished.
async function refreshSurfaces() {
  if (!S.viewer) return null;
  const t0 = performance.now();
  // The hashes of the surfaces held: the server sends only the tissues that changed.
  const have = S.viewer.meshes.map(m => m.hash).filter(Boolean).join(",");
  const r = await api("GET", sp("/surfaces?format=bin&max_edge_mm=0.5" + (have ? "&have=" + have : "")), undefined, { raw: true });
  const buf = await r.arrayBuffer();
  const t1 = performance.now();
  const list = EyeGL.parseSurfaces(buf);
  const t2 = performance.now();
  S.viewer.setSurfaces(list, S.tissueColours);
  S.viewer.gl.finish();
  const t3 = performance.now();
  renderTissueToggles();
  // What came over the wire (the gzip-compressed length) and what it inflated to.
  const wire = Number(r.headers.get("content-length")) || buf.byteLength;
  return { fetch_ms: t1 - t0, bytes: buf.byteLength, wire_bytes: wire, sent: list.filter(x => !x.same).length, parse_ms: t2 - t1, upload_draw_ms: t3 - t2 };
}
function renderTissueToggles() {
  const box = $("tissues"); box.innerHTML = "";
  for (const m of S.viewer.meshes) {
    const l = document.createElement("label");
    const hex = "#" + m.colour.map(v => Math.round(v * 255).toString(16).padStart(2, "0")).join("");
    l.innerHTML = `<input type="checkbox" ${m.visible ? "checked" : ""}><input type="color" value="${hex}">${m.name}`;
    const [cb, col] = l.querySelectorAll("input");
    cb.onchange = () => { m.visible = cb.checked; S.viewer.draw(); };
    col.oninput = () => { const v = col.value; m.colour = [1, 3, 5].map(i => parseInt(v.substr(i, 2), 16) / 255); S.viewer.draw(); };
    box.appendChild(l);
  }
}

// An edit's reply carries the new overlay and measurements; then the 3D surfaces follow.
async function applyEdit(reply, t0) {
  S.overlay = reply.overlay; S.errorAt = (reply.overlay && reply.overlay.model_error_at) || [];
  if (S.mesh) clearMesh("the model changed: mesh it again");
  // The surfaces request goes out first; the overlay and measurements are drawn meanwhile.
  const surfaces = refreshSurfaces();
  if (reply.measurements) showMeasurements(reply.measurements);
  draw();
  const t1 = performance.now();
  const parts = await surfaces;
  const t2 = performance.now();
  S.lastEdit = { point: reply.point, server_ms: reply.server_ms, overlay_ms: t1 - t0, total_ms: t2 - t0, ...(parts || {}) };
  S.edits = (S.edits || 0) + 1;
  const p = reply.point;
  $("edit-text").textContent = (p ? `${p.structure}#${p.index}: ${p.snapped ? "snapped to the contour" : "kept as a correction point"}${p.distance_px != null ? ` (${p.distance_px.toFixed(1)} px from it)` : ""}; ` : "")
    + `model ${reply.server_ms.toFixed(0)} ms on the server, spline ${(t1 - t0).toFixed(0)} ms, 3D ${(t2 - t0).toFixed(0)} ms`;
}
async function addPoint(x, y) {
  const t0 = performance.now();
  const r = await edit(() => api("POST", sp("/features"), { structure: $("feature-structure").value, x, y }));
  await applyEdit(r, t0);
}
async function movePoint(p, x, y) {
  const t0 = performance.now();
  const r = await edit(() => api("PUT", sp(`/features/${p.structure}/${p.index}`), { x, y }));
  await applyEdit(r, t0);
}
async function deletePoint(p) {
  const t0 = performance.now();
  const r = await edit(() => api("DELETE", sp(`/features/${p.structure}/${p.index}`)));
  await applyEdit(r, t0);
}
async function setAxis(apex, pole) {
  const t0 = performance.now();
  await applyEdit(await edit(() => api("PUT", sp("/axis"), { apex, pole })), t0);
}

// ---------- mesh (eyeforge mesh on the server) ----------
function clearMesh(text) {
  S.mesh = null;
  $("mesh-quality").querySelector("tbody").innerHTML = ""; $("mesh-files").innerHTML = "";
  $("mesh-text").textContent = text;
}
async function mesh() {
  const body = { size: Number($("mesh-size").value), order: Number($("mesh-order").value), dim: Number($("mesh-dim").value) };
  const seg = $("mesh-segments").value.trim();
  if (body.dim === 3 && seg) body.segments = Number(seg);
  $("btn-mesh").disabled = true; $("mesh-text").textContent = "meshing…";
  const t0 = performance.now();
  try { showMesh(await api("POST", sp("/mesh"), body), performance.now() - t0); }
  catch (e) { clearMesh("not meshed: " + e.message); }
  finally { $("btn-mesh").disabled = false; }
}
const fmt = (v, d) => v == null ? "—" : Number(v).toFixed(d);
function showMesh(r, ms) {
  clearMesh("");
  S.mesh = r;
  const q = r.report;
  $("mesh-text").textContent = `${q.elements} elements (${q.kinds.join(", ")}), ${q.nodes} nodes, ${q.dim}D, size ${r.spec.size} mm; meshed in ${(r.seconds_2d + r.seconds_3d).toFixed(2)} s (${(ms / 1000).toFixed(2)} s round trip)`
    + (r.warnings.length ? "; " + r.warnings.join("; ") : "");
  const tb = $("mesh-quality").querySelector("tbody");
  for (const t of q.tissues.concat([q.total])) {
    const tr = document.createElement("tr");
    if (t === q.total) tr.className = "total";
    const ve = t.volume_error == null ? "—" : (100 * t.volume_error).toFixed(2) + " %";
    // The bounds an FE analyst checks (docs/meshing.md): none below 5° or a scaled Jacobian
    // of 0.1 (red), and at most 1 % below 10° (amber). 2D angles are triangle angles.
    const below10 = t.below_deg ? t.below_deg[1] / Math.max(t.elements, 1) : null;
    const angCls = t.min_angle_deg < 5 ? "out" : t.min_angle_deg < 10 ? "warn" : "";
    const sjCls = t.worst_scaled_jacobian < 0.1 ? "out" : "";
    const b10Cls = below10 != null && below10 > 0.01 ? "warn" : "";
    tr.innerHTML = `<td class="l">${t.name}</td><td>${t.elements}</td><td class="${angCls}">${fmt(t.min_angle_deg, 1)}</td><td>${fmt(t.max_angle_deg, 1)}</td><td class="${b10Cls}">${below10 == null ? "—" : (100 * below10).toFixed(2) + " %"}</td><td>${fmt(t.worst_aspect_ratio, 2)}</td><td class="${sjCls}">${fmt(t.worst_scaled_jacobian, 3)}</td><td class="${t.inverted ? "out" : ""}">${t.inverted}</td><td>${ve}</td>`;
    tb.appendChild(tr);
  }
  const box = $("mesh-files");
  for (const f of r.files) {
    const a = document.createElement("a"); a.href = f.url; a.download = f.name;
    a.textContent = `${f.name} (${f.bytes < 1e6 ? (f.bytes / 1024).toFixed(0) + " KiB" : (f.bytes / 1048576).toFixed(1) + " MiB"})`;
    box.appendChild(a);
  }
}

// ---------- live lens (the mass-spring simulation runs on the server) ----------
function stopSimView() {
  S.sim = null; S.simDrag = null;
  if (S.simViewer) { S.simViewer.marker = null; S.simViewer.setSurfaces([], {}); }
  $("btn-sim-reset").disabled = true; $("sim-text").textContent = "";
}
async function startSim() {
  $("btn-sim").disabled = true; $("sim-text").textContent = "simplifying the lens and setting up the springs…";
  try {
    await connectWs();
    const r = await api("POST", sp("/sim"), {});
    S.sim = { info: r.info, rest: r.rest, fixed: new Set(r.fixed), frames: 0, last: r.state, sent: 0 };
    const idx = Uint32Array.from(r.triangles.flat());
    S.simViewer.setSurfaces([{ name: r.info.tissue, pos: Float32Array.from(r.state.positions), idx }], S.tissueColours);
    S.simViewer.marker = null; S.simViewer.draw();
    $("btn-sim-reset").disabled = false;
    $("sim-text").textContent = `${r.info.vertices} vertices, ${r.info.triangles} triangles (from ${r.info.simplified_from ?? r.info.vertices}), equator held (${r.info.fixed} vertices); implicit Euler, ${r.info.dt_ms} ms steps`;
  } catch (e) { $("sim-text").textContent = "no simulation: " + e.message; }
  finally { $("btn-sim").disabled = false; }
}
function simFrame(e) {
  if (!S.sim || !S.simViewer) return;
  S.sim.frames++; S.sim.last = e;
  S.simViewer.updatePositions(S.sim.info.tissue, Float32Array.from(e.positions));
  if (e.error) msg(e.error, "err");
  $("sim-text").textContent = `t = ${e.t_ms.toFixed(0)} ms, ${e.held == null ? "nothing held" : "holding vertex " + e.held}, max displacement ${e.max_displacement_mm.toFixed(3)} mm`
    + (e.resting ? ", at rest" : `, ${e.frames_per_second.toFixed(0)} frames/s, ${e.real_time_factor.toFixed(2)}× real time`);
}
function simSend(m) {
  if (S.ws && S.ws.readyState === 1) S.ws.send(JSON.stringify(m));
  else api("POST", sp("/sim/command"), m).catch(() => { });
}
function simDown(e) {
  if (!S.sim || e.button !== 0) return false;
  const r = $("sim-canvas").getBoundingClientRect();
  // The held equator cannot move: pick among the free vertices.
  const i = S.simViewer.pick(S.sim.info.tissue, e.clientX - r.left, e.clientY - r.top, 12, k => S.sim.fixed.has(k));
  if (i == null) return false;
  const pos = S.simViewer.meshes[0].pos;
  S.simDrag = { i, p0: [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]], sx: e.clientX, sy: e.clientY, at: 0 };
  S.simViewer.marker = { name: S.sim.info.tissue, index: i }; S.simViewer.draw();
  simSend({ type: "drag", vertex: i, target: S.simDrag.p0 });
  return true;
}
function simMove(e) {
  const d = S.simDrag; if (!d) return;
  const now = performance.now(); if (now - d.at < 15) return; d.at = now;
  let t = S.simViewer.dragTarget(d.p0, e.clientX - d.sx, e.clientY - d.sy);
  // Keep within the server's limit around the rest position.
  const r0 = S.sim.rest.slice(3 * d.i, 3 * d.i + 3), lim = 0.98 * S.sim.info.max_drag_mm;
  const off = t.map((v, k) => v - r0[k]), len = Math.hypot(...off);
  if (len > lim) t = r0.map((v, k) => v + off[k] * lim / len);
  d.target = t; S.sim.sent++;
  simSend({ type: "drag", vertex: d.i, target: t });
}
function simUp() {
  if (!S.simDrag) return;
  S.simDrag = null; simSend({ type: "release" });
}

// ---------- 2D canvas ----------
const cv = $("image-canvas"), cx = cv.getContext("2d");
function toImg(e) { const r = cv.getBoundingClientRect(); const v = S.view; return [(e.clientX - r.left - v.x) / v.s - 0.5, (e.clientY - r.top - v.y) / v.s - 0.5]; }
function toScr(p) { const v = S.view; return [(p[0] + 0.5) * v.s + v.x, (p[1] + 0.5) * v.s + v.y]; }
function fit() {
  if (!S.img) return;
  const w = cv.clientWidth, h = cv.clientHeight;
  const s = Math.min(w / S.img.width, h / S.img.height) * 0.95;
  S.view = { s, x: (w - S.img.width * s) / 2, y: (h - S.img.height * s) / 2 }; draw();
}
function path(pts, close) {
  cx.beginPath();
  pts.forEach((p, i) => { const q = toScr(p); i ? cx.lineTo(q[0], q[1]) : cx.moveTo(q[0], q[1]); });
  if (close) cx.closePath();
}
function shapeOutline(sh) {
  if (sh.rect) { const [a, b, c, d] = sh.rect; return [[a, b], [c, b], [c, d], [a, d]]; }
  if (sh.circle) { const [x, y, r] = sh.circle; return Array.from({ length: 64 }, (_, k) => [x + r * Math.cos(k * Math.PI / 32), y + r * Math.sin(k * Math.PI / 32)]); }
  if (sh.polygon) return sh.polygon;
  return [];
}
function draw() {
  const w = cv.clientWidth, h = cv.clientHeight;
  if (cv.width !== w || cv.height !== h) { cv.width = w; cv.height = h; }
  cx.setTransform(1, 0, 0, 1, 0, 0); cx.fillStyle = "#333"; cx.fillRect(0, 0, w, h);
  if (!S.img) { $("cut-legend").hidden = true; return; }
  const v = S.view;
  cx.imageSmoothingEnabled = v.s < 4;
  const b = Number($("view-brightness").value), c = Number($("view-contrast").value);
  if (b || c) cx.filter = `brightness(${1 + b / 100}) contrast(${1 + c / 100})`;
  cx.drawImage(S.channelImg || S.img, v.x, v.y, S.img.width * v.s, S.img.height * v.s);
  cx.filter = "none";
  cx.globalAlpha = Number($("view-opacity").value) / 100;
  // init regions
  cx.setLineDash([6, 4]); cx.lineWidth = 1.5;
  for (const st of (S.info.structures || [])) {
    cx.strokeStyle = colourOf(st.name);
    for (const sh of st.init) { path(shapeOutline(sh), true); cx.stroke(); }
  }
  cx.setLineDash([]);
  // contours (final and live)
  cx.lineWidth = 1.5;
  for (const [name, cs] of Object.entries(S.contours)) { cx.strokeStyle = colourOf(name); for (const c of cs) { path(c.points, true); cx.stroke(); } }
  if (S.live) { cx.strokeStyle = "#fff"; cx.lineWidth = 2; for (const c of S.live.contours) { path(c.points, true); cx.stroke(); } }
  const ov = S.overlay;
  if (ov) {
    cx.strokeStyle = "rgba(255,255,255,0.9)"; cx.lineWidth = 1.2;
    for (const c of ov.chains) for (const side of c.sides) { path(side, false); cx.stroke(); }
    cx.fillStyle = "rgba(255,23,68,0.8)";
    for (const c of ov.chains) for (const side of c.knots) for (const p of side) { const q = toScr(p); cx.fillRect(q[0] - 1.5, q[1] - 1.5, 3, 3); }
    if (ov.axis) {
      const a = ov.axis, d = a.direction, L = Math.max(S.img.width, S.img.height);
      cx.setLineDash([8, 5]); cx.strokeStyle = ov.axis.manual ? "#ffea00" : "#fff"; cx.lineWidth = 1.5;
      path([[a.apex[0] - d[0] * L * 0.1, a.apex[1] - d[1] * L * 0.1], [a.pole[0] + d[0] * L * 0.1, a.pole[1] + d[1] * L * 0.1]], false); cx.stroke();
      cx.setLineDash([]);
      for (const [p, col] of [[a.apex, "#00e676"], [a.pole, "#ff1744"]]) { const q = toScr(p); cx.fillStyle = col; cx.beginPath(); cx.arc(q[0], q[1], 6, 0, 7); cx.fill(); }
    }
    for (const p of ov.manual) {
      const q = toScr(p.position);
      if (p.snapped) { cx.fillStyle = "#00e676"; cx.strokeStyle = "#003d1a"; cx.beginPath(); cx.arc(q[0], q[1], 5, 0, 7); cx.fill(); cx.stroke(); }
      else { cx.strokeStyle = "#ff9100"; cx.lineWidth = 2.5; cx.beginPath(); cx.moveTo(q[0], q[1] - 7); cx.lineTo(q[0] + 7, q[1]); cx.lineTo(q[0], q[1] + 7); cx.lineTo(q[0] - 7, q[1]); cx.closePath(); cx.stroke(); }
    }
  }
  // Where tissue was cut off the outer wall: each cut's two ends (white, where the outline
  // leaves and rejoins the wall) and its centre (red ×), as in the CLI's overlay.png.
  cx.globalAlpha = 1;
  const cuts = Object.values(S.cuts).flat();
  for (const c of cuts) {
    const q = toScr(c.centre);
    for (const [w, col] of [[5, "#000"], [2.5, "#e60000"]]) {
      cx.strokeStyle = col; cx.lineWidth = w; cx.beginPath();
      cx.moveTo(q[0] - 6, q[1] - 6); cx.lineTo(q[0] + 6, q[1] + 6); cx.moveTo(q[0] - 6, q[1] + 6); cx.lineTo(q[0] + 6, q[1] - 6); cx.stroke();
    }
    for (const e of c.ends) { const p = toScr(e); cx.fillStyle = "#fff"; cx.strokeStyle = "#000"; cx.lineWidth = 2; cx.beginPath(); cx.arc(p[0], p[1], 5, 0, 7); cx.fill(); cx.stroke(); }
  }
  $("cut-legend").hidden = !cuts.length;
  $("cut-count").textContent = cuts.length ? `(${cuts.length} cut${cuts.length === 1 ? "" : "s"}: ${cuts.map(c => c.area_mm2 == null ? `${c.area_px} px²` : `${c.area_mm2.toFixed(2)} mm²`).join(", ")})` : "";
  // Where the model could not be assembled: the place the error names, ringed.
  for (const p of S.errorAt || []) { const q = toScr(p); cx.strokeStyle = "#ff1744"; cx.lineWidth = 3; cx.beginPath(); cx.arc(q[0], q[1], 28, 0, 7); cx.stroke(); }
  if (S.scaleBar) {
    const { a, b } = S.scaleBar, qa = toScr(a), qb = toScr(b);
    cx.strokeStyle = "#00e5ff"; cx.lineWidth = 2; cx.beginPath(); cx.moveTo(qa[0], qa[1]); cx.lineTo(qb[0], qb[1]); cx.stroke();
    for (const q of [qa, qb]) { cx.beginPath(); cx.arc(q[0], q[1], 4, 0, 7); cx.stroke(); }
    cx.fillStyle = "#00e5ff"; cx.font = "12px sans-serif"; cx.fillText(`${Math.hypot(b[0] - a[0], b[1] - a[1]).toFixed(1)} px`, qb[0] + 8, qb[1] - 8);
  }
  if (S.stroke) {
    const st = S.stroke; cx.globalAlpha = 0.45; cx.strokeStyle = st.mode === "add" ? colourOf(st.name) : "#000";
    cx.lineCap = "round"; cx.lineJoin = "round"; cx.lineWidth = 2 * st.radius * v.s;
    path(st.points.length > 1 ? st.points : [st.points[0], st.points[0]], false); cx.stroke();
    cx.globalAlpha = 1; cx.lineCap = "butt"; cx.lineJoin = "miter";
  }
  if (S.cdrag) {
    const a = toScr(S.cdrag.from), b = toScr(S.cdrag.to);
    cx.strokeStyle = "#fff"; cx.lineWidth = 1.5; cx.beginPath(); cx.arc(a[0], a[1], S.cdrag.radius * v.s, 0, 7); cx.stroke();
    cx.beginPath(); cx.moveTo(a[0], a[1]); cx.lineTo(b[0], b[1]); cx.stroke();
  }
  if (S.preview) { cx.strokeStyle = "#fff"; cx.setLineDash([3, 3]); path(shapeOutline(S.preview), true); cx.stroke(); cx.setLineDash([]); }
  if (S.poly.length) { cx.strokeStyle = "#fff"; path(S.poly, false); cx.stroke(); }
}
const tool = () => document.querySelector("input[name=tool]:checked").value;
function nearestManual(p, px = 10) {
  if (!S.overlay) return null;
  let best = null, bd = px / S.view.s;
  for (const m of S.overlay.manual) { const d = Math.hypot(m.position[0] - p[0], m.position[1] - p[1]); if (d < bd) { bd = d; best = m; } }
  return best;
}
function nearAxisHandle(p) {
  const a = S.overlay && S.overlay.axis; if (!a) return null;
  const r = 10 / S.view.s;
  if (Math.hypot(a.apex[0] - p[0], a.apex[1] - p[1]) < r) return "apex";
  if (Math.hypot(a.pole[0] - p[0], a.pole[1] - p[1]) < r) return "pole";
  return null;
}
cv.addEventListener("contextmenu", e => e.preventDefault());
cv.addEventListener("wheel", e => {
  e.preventDefault();
  const r = cv.getBoundingClientRect(), mx = e.clientX - r.left, my = e.clientY - r.top;
  const k = Math.exp(-e.deltaY * 0.0015), v = S.view;
  const s = Math.max(0.05, Math.min(64, v.s * k)), f = s / v.s;
  S.view = { s, x: mx - (mx - v.x) * f, y: my - (my - v.y) * f }; draw();
}, { passive: false });
cv.addEventListener("mousedown", e => {
  if (!S.img) return;
  const p = toImg(e), t = tool();
  if (e.button === 1 || t === "pan") { S.drag = { kind: "pan", sx: e.clientX, sy: e.clientY, v: { ...S.view } }; return; }
  if (t === "rect" || t === "circle") { S.drag = { kind: t, p0: p }; return; }
  if (t === "polygon") {
    if (e.detail >= 2 && S.poly.length >= 3) { const poly = S.poly.slice(); S.poly = []; addShape({ polygon: poly }); draw(); return; }
    S.poly.push(p); draw(); return;
  }
  if (t === "point") {
    const m = nearestManual(p);
    if (e.button === 2) { if (m) deletePoint(m); return; }
    if (m) { S.drag = { kind: "point", m, p }; return; }
    addPoint(p[0], p[1]); return;
  }
  if (t === "axis") { const h = nearAxisHandle(p); if (h) S.drag = { kind: "axis", h, p }; }
  if ((t === "brush" || t === "eraser") && e.button === 0) {
    const name = editableStructure(); if (!name) return;
    S.stroke = { name, mode: t === "brush" ? "add" : "erase", radius: brushRadius(), points: [p] };
    S.drag = { kind: "stroke" }; draw(); return;
  }
  if (t === "contour" && e.button === 0) {
    const name = editableStructure(); if (!name) return;
    S.cdrag = { name, from: p, to: p, radius: brushRadius() };
    S.drag = { kind: "cdrag" }; draw(); return;
  }
  if (t === "scalebar" && e.button === 0) {
    if (!S.scaleBar) { S.scaleBar = { a: p, b: p }; draw(); return; }
    const bar = { a: S.scaleBar.a, b: p }; S.scaleBar = null; draw();
    const len = Math.hypot(bar.b[0] - bar.a[0], bar.b[1] - bar.a[1]);
    if (len < 2) return;
    const mm = Number(prompt(`The bar is ${len.toFixed(1)} px long. Its length in mm:`, "1"));
    if (mm > 0) setScale("px_per_mm", Math.round(len / mm * 1e4) / 1e4);
  }
});
window.addEventListener("mousemove", e => {
  if (S.img && e.target === cv) {
    const p = toImg(e); $("cursor").textContent = `x ${p[0].toFixed(1)}, y ${p[1].toFixed(1)} px; zoom ${S.view.s.toFixed(2)}×`;
    S.hover = tool() === "point" ? nearestManual(p) : null;
    if (S.scaleBar) { S.scaleBar.b = p; draw(); }
  }
  const d = S.drag; if (!d) return;
  if (d.kind === "pan") { S.view = { ...d.v, x: d.v.x + e.clientX - d.sx, y: d.v.y + e.clientY - d.sy }; draw(); return; }
  const p = toImg(e);
  if (d.kind === "rect") S.preview = { rect: [Math.min(d.p0[0], p[0]), Math.min(d.p0[1], p[1]), Math.max(d.p0[0], p[0]), Math.max(d.p0[1], p[1])] };
  if (d.kind === "circle") S.preview = { circle: [d.p0[0], d.p0[1], Math.hypot(p[0] - d.p0[0], p[1] - d.p0[1])] };
  if (d.kind === "point") { d.p = p; d.m.position = p; d.m.snapped = false; }
  if (d.kind === "axis") { d.p = p; S.overlay.axis[d.h] = p; }
  if (d.kind === "stroke") {
    const q = S.stroke.points[S.stroke.points.length - 1];
    // A point every quarter radius is enough for a swept disc.
    if (Math.hypot(p[0] - q[0], p[1] - q[1]) >= 0.25 * S.stroke.radius) S.stroke.points.push(p);
  }
  if (d.kind === "cdrag") S.cdrag.to = p;
  draw();
});
window.addEventListener("mouseup", () => {
  const d = S.drag; S.drag = null; if (!d) return;
  if ((d.kind === "rect" || d.kind === "circle") && S.preview) {
    const sh = S.preview; S.preview = null;
    if ((sh.rect && sh.rect[2] - sh.rect[0] > 2) || (sh.circle && sh.circle[2] > 2)) addShape(sh); else draw();
  }
  if (d.kind === "point") movePoint(d.m, d.p[0], d.p[1]);
  if (d.kind === "axis") { const a = S.overlay.axis; setAxis(a.apex, a.pole); }
  if (d.kind === "stroke") {
    const st = S.stroke;
    contourEdit(st.name, { brush: { mode: st.mode, radius_px: st.radius, stroke: st.points } }).then(() => { S.stroke = null; draw(); });
  }
  if (d.kind === "cdrag") {
    const c = S.cdrag; S.cdrag = null;
    if (Math.hypot(c.to[0] - c.from[0], c.to[1] - c.from[1]) > 0.2) contourEdit(c.name, { drag: { from: c.from, to: c.to, radius_px: c.radius } });
    else draw();
  }
});
window.addEventListener("resize", () => { draw(); S.viewer && S.viewer.draw(); S.simViewer && S.simViewer.draw(); });

S.draw = draw;

// ---------- controls ----------
$("btn-phantom").onclick = () => openSession({ source: "phantom", seed: Number($("ph-seed").value), style: $("ph-style").value, px_per_mm: Number($("ph-ppm").value) });
$("btn-open").onclick = () => {
  const v = $("file-list").value; if (!v) return;
  const kind = $("file-list").selectedOptions[0].dataset.kind;
  openSession({ source: kind === "spec" ? "spec" : "file", path: v });
};
$("upload").onchange = async () => {
  const f = $("upload").files[0]; if (!f) return;
  const name = f.name.replace(/[^A-Za-z0-9._-]/g, "_");
  const r = await fetch(`/api/sessions/upload?name=${encodeURIComponent(name)}`, { method: "POST", body: f, headers: { "content-type": "application/octet-stream" } });
  const j = await r.json(); if (!r.ok) { msg(j.error, "err"); return; }
  await adopt(j);
};
$("btn-schematic").onclick = () => openSession({ source: "schematic", eye: $("schematic-eye").value });
$("structure").onchange = syncStructureForm;
$("btn-delete-structure").onclick = async () => { const st = currentStructure(); if (st) { await edit(() => api("DELETE", sp(`/structures/${st.name}`))); await refreshInfo(); } };
$("contains").onchange = async () => {
  const st = currentStructure(); if (!st || !specStructure(st.name)) return;
  const spec = JSON.parse(JSON.stringify(S.spec));
  spec.segment.structure.find(s => s.name === st.name).contains = $("contains").value.split(/[\s,]+/).filter(Boolean);
  try { await putSpec(spec); } catch (_) { syncStructureForm(); }
};
$("btn-undo").onclick = undo;
$("btn-redo").onclick = redo;
$("scale-method").onchange = () => {
  const m = $("scale-method").value, sc = S.spec && S.spec.model_spec.scale;
  const own = S.spec && S.spec.segment && S.spec.segment.px_per_mm;
  $("scale-value").value = sc && sc[SCALE_FIELD[m]] != null ? sc[SCALE_FIELD[m]] : m === "circumference" ? 74.5 : m === "px_per_mm" && own ? own : "";
  $("scale-unit").textContent = m === "px_per_mm" ? "px/mm" : "mm";
};
$("btn-scale").onclick = () => setScale($("scale-method").value, Number($("scale-value").value));
$("view-channel").onchange = async () => {
  const ch = $("view-channel").value;
  if (!ch || !S.img) { S.channelImg = null; draw(); return; }
  const im = new Image(); im.src = sp(`/channel/${ch}`);
  try { await im.decode(); S.channelImg = im; } catch (_) { msg(`the ${ch} channel could not be shown`, "err"); }
  draw();
};
for (const id of ["view-brightness", "view-contrast", "view-opacity"]) $(id).oninput = () => draw();
// Keyboard: Esc cancels, Delete removes, Ctrl+Z / Ctrl+Shift+Z (Ctrl+Y) undo and redo.
window.addEventListener("keydown", e => {
  if (e.target.closest && e.target.closest("input, select, textarea")) return;
  const k = e.key.toLowerCase(), mod = e.ctrlKey || e.metaKey;
  if (k === "escape") { S.poly = []; S.preview = null; S.scaleBar = null; S.stroke = null; S.cdrag = null; if (S.drag && S.drag.kind !== "pan") S.drag = null; draw(); }
  else if (mod && k === "z") { e.preventDefault(); (e.shiftKey ? redo : undo)(); }
  else if (mod && k === "y") { e.preventDefault(); redo(); }
  else if (k === "delete" || k === "backspace") {
    e.preventDefault();
    if (S.poly.length) { S.poly.pop(); draw(); }
    else if (S.hover) { const m = S.hover; S.hover = null; deletePoint(m); }
    else if (currentStructure()) $("btn-delete-structure").click();
  }
});
// With a new name typed, grow/shrink is that new structure's choice, not an edit of the selected one.
for (const r of document.querySelectorAll("input[name=evolve]")) r.onchange = async () => { if ($("new-structure").value.trim()) return; const st = currentStructure(); if (st) await putStructure(st.name, st.init, r.value, st.params, st.snap && r.value === "grow"); };
$("btn-apply-params").onclick = async () => { const st = currentStructure(); if (st) await putStructure(st.name, st.init, st.evolve, readParams(), st.snap); };
$("btn-segment").onclick = () => segment();
$("btn-segment-one").onclick = () => { const st = currentStructure(); if (st) segment(st.name); else msg("select the structure to segment again", "err"); };
// The automatic initialisation's proposals replace the structures (one click, then Segment).
$("btn-auto").onclick = async () => {
  const r = await edit(() => api("POST", sp("/auto-init")));
  $("progress-text").textContent = r.notes.join("; ");
  await refreshInfo(); draw();
};
$("btn-stop").onclick = () => { if (S.ws && S.ws.readyState === 1) S.ws.send(JSON.stringify({ type: "stop" })); else api("POST", sp("/segment/stop")); };
$("btn-reset-axis").onclick = async () => { const t0 = performance.now(); await applyEdit(await edit(() => api("DELETE", sp("/axis"))), t0); };
$("btn-save").onclick = async () => {
  const dir = $("save-dir").value;
  let r;
  try {
    r = await api("POST", sp("/save"), { dir });
  } catch (e) {
    // An existing directory is replaced only when the user says so, after seeing what it holds.
    if (e.status !== 409 || !e.message.includes("overwrite")) throw e;
    if (!confirm(`${e.message}\n\nReplace ${dir}/ and everything in it?`)) return;
    r = await api("POST", sp("/save"), { dir, overwrite: true });
  }
  const gone = r.replaced.length ? `; replaced ${r.replaced.join(", ")}` : "";
  $("save-text").textContent = `saved ${r.files.join(", ")} in ${r.dir}/${gone}; reproduce: ${r.reproduce}`;
  loadFiles();
};
$("btn-fit").onclick = fit;
$("cutaway").onchange = () => { if (S.viewer) { S.viewer.cutaway = $("cutaway").checked; S.viewer.draw(); } };
$("btn-view-reset").onclick = () => S.viewer && S.viewer.resetView();
$("btn-mesh").onclick = mesh;
$("btn-sim").onclick = startSim;
$("btn-sim-reset").onclick = () => simSend({ type: "reset" });
window.addEventListener("mousemove", simMove);
window.addEventListener("mouseup", simUp);

async function loadFiles() {
  const { files } = await api("GET", "/api/files");
  const sel = $("file-list"); const cur = sel.value; sel.length = 1;
  for (const f of files) { const o = document.createElement("option"); o.value = f.path; o.dataset.kind = f.kind; o.textContent = `${f.path}${f.kind === "spec" ? " (session)" : ""}`; sel.appendChild(o); }
  if ([...sel.options].some(o => o.value === cur)) sel.value = cur;
}
// Files added to the working directory since the page loaded show when the list is opened.
$("file-list").onfocus = () => loadFiles().catch(() => {});
// Autosaved sessions (newest first); choosing one reopens it with its segmentation.
async function loadSessions() {
  const { sessions } = await api("GET", "/api/sessions");
  const sel = $("session-list"); sel.length = 1;
  for (const r of sessions) {
    const o = document.createElement("option"); o.value = r.id;
    const when = new Date(r.updated * 1000).toLocaleString();
    o.textContent = `${r.id.slice(0, 8)}… ${describeOrigin(r.origin)} · ${when}${r.segmented ? " · segmented" : ""}${r.id === S.id ? " (this tab)" : ""}`;
    sel.appendChild(o);
  }
}
$("session-list").onfocus = () => loadSessions().catch(() => {});
$("session-list").onchange = async () => {
  const id = $("session-list").value; if (!id) return;
  $("session-list").value = "";
  if (id !== S.id) await reopenSession(id);
};
// A session in memory is answered as it is; one evicted or of an earlier server run is read
// back from its autosave under the same id.
async function reopenSession(id) {
  const info = await api("POST", "/api/sessions", { source: "autosave", id });
  await adopt(info);
}
(async function init() {
  try { S.viewer = new EyeGL.Viewer($("gl-canvas")); } catch (e) { msg("3D view: " + e.message, "err"); }
  try { S.simViewer = new EyeGL.Viewer($("sim-canvas"), { cutaway: false, onDown: simDown }); } catch (e) { msg("simulation view: " + e.message, "err"); }
  PARAMS = await api("GET", "/api/parameters");
  for (const e of await api("GET", "/api/schematic-eyes")) { const o = document.createElement("option"); o.value = o.textContent = e; $("schematic-eye").appendChild(o); }
  await loadFiles();
  renderParams({});
  // Reopen the session named in the address (a reload keeps its segmentation and model).
  const m = /^#\/session\/([0-9a-f]{32})$/.exec(location.hash);
  if (m) {
    try {
      await reopenSession(m[1]);
    } catch (e) {
      history.replaceState(null, "", "#");
      msg("the session of this address is neither on the server nor autosaved; open the image or the saved session again", "err");
    }
  }
  document.body.dataset.ready = "1";
})();
