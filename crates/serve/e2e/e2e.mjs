// Browser end-to-end test of the workbench: a whole session on a phantom in headless
// Chromium (Debian's /usr/bin/chromium, driven by playwright-core).
//
//   node e2e.mjs            (env: EYEFORGE_BIN = the eyeforge binary, CHROMIUM = the browser,
//                            EYEFORGE_SCREENSHOTS = directory for the PNG screenshots)
//
// Places a region, segments (frames streamed over the WebSocket), adds and drags a feature
// point and checks it snapped, checks the 3D canvas has drawn pixels, downloads model.json and
// compares it byte for byte with what `eyeforge build` writes for the saved spec + features;
// meshes the model and downloads the report and a mesh; drags a vertex of the live lens.
// Prints the timing table of the edits (median of several) and the frame rate.
import { spawn, execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { chromium } from "playwright-core";

const here = path.dirname(new URL(import.meta.url).pathname);
const bin = process.env.EYEFORGE_BIN || path.resolve(here, "../../../target/release/eyeforge");
const browserPath = process.env.CHROMIUM || "/usr/bin/chromium";
const shots = process.env.EYEFORGE_SCREENSHOTS || "";
const work = fs.mkdtempSync(path.join(os.tmpdir(), "eyeforge-e2e-"));
const profile = fs.mkdtempSync(path.join(os.tmpdir(), "eyeforge-e2e-profile-"));

const errors = [];
function fail(msg) { console.error("e2e FAILED: " + msg + (errors.length ? "\nbrowser errors: " + errors.join("; ") : "")); cleanup(); process.exit(1); }
function check(cond, msg) { if (!cond) fail(msg); console.log("ok   " + msg); }
const median = xs => { const s = [...xs].sort((a, b) => a - b); return s.length ? (s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2) : NaN; };

let server = null, browser = null;

// A screenshot scaled by `scale` in the page (smaller PNG files for the docs).
async function shot(page, target, file, scale) {
  const buf = await target.screenshot();
  const data = await page.evaluate(async ([b64, k]) => {
    const im = new Image(); im.src = "data:image/png;base64," + b64; await im.decode();
    const c = document.createElement("canvas"); c.width = Math.round(im.width * k); c.height = Math.round(im.height * k);
    const g = c.getContext("2d"); g.imageSmoothingQuality = "high"; g.drawImage(im, 0, 0, c.width, c.height);
    return c.toDataURL("image/png").split(",")[1];
  }, [buf.toString("base64"), scale]);
  fs.writeFileSync(path.join(shots, file), Buffer.from(data, "base64"));
}
function cleanup() {
  try { if (browser) browser.close(); } catch (_) { }
  if (server) server.kill("SIGINT");
  try { fs.rmSync(profile, { recursive: true, force: true }); } catch (_) { }
}

async function startServer() {
  server = spawn(bin, ["serve", "--port", "0", work], { stdio: ["ignore", "pipe", "pipe"] });
  return await new Promise((resolve, reject) => {
    let err = "";
    const t = setTimeout(() => reject(new Error("server did not start: " + err)), 30000);
    server.stderr.on("data", d => {
      err += d;
      const m = /listening on (http:\/\/[0-9.:]+)\/\?token=([0-9a-f]+)/.exec(err);
      if (m) { clearTimeout(t); resolve({ base: m[1], token: m[2] }); }
    });
    server.on("exit", c => reject(new Error(`server exited ${c}: ${err}`)));
  });
}

async function main() {
  const { base, token } = await startServer();
  console.log(`server ${base}, working directory ${work}`);
  // A fresh profile directory (the --user-data-dir of the launch).
  const ctx = await chromium.launchPersistentContext(profile, {
    executablePath: browserPath, headless: true,
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--disable-background-networking",
      "--disable-component-update", "--disable-sync", "--no-first-run",
      "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
    viewport: { width: 1280, height: 760 }, acceptDownloads: true,
  });
  browser = ctx;
  const page = ctx.pages()[0] || await ctx.newPage();
  page.on("pageerror", e => errors.push(String(e)));
  page.on("console", m => { if (m.type() === "error") errors.push(m.text()); });
  await page.goto(`${base}/?token=${token}`);
  await page.waitForSelector("body[data-ready='1']", { timeout: 20000 });

  // 1. A phantom session.
  await page.click("#btn-phantom");
  await page.waitForFunction(() => window.__wb.img && document.querySelectorAll("#structure option").length === 5, null, { timeout: 60000 });
  check(true, "phantom session opened with its 5 structures");
  // Start simulation before there is a model: it says why, and the button stays usable (it
  // once stayed disabled until a reload).
  const nErrors = errors.length;
  await page.click("#btn-sim");
  await page.waitForFunction(() => document.getElementById("sim-text").textContent.startsWith("no simulation"), null, { timeout: 30000 });
  // The browser logs the refusal (409) it was sent as a console error: that one is expected.
  errors.push(...errors.splice(nErrors).filter(e => !/status of 409/.test(e)));
  const simEnabled = await page.evaluate(() => !document.getElementById("btn-sim").disabled);
  check(simEnabled, `Start simulation before a model: "${await page.evaluate(() => document.getElementById("sim-text").textContent)}", and the button is enabled again`);

  // A name typed for a new structure: grow/shrink is its choice; the selected lens stays.
  await page.selectOption("#structure", "lens");
  await page.fill("#new-structure", "extra");
  await page.check("input[name=evolve][value=shrink]");
  await page.waitForTimeout(300);
  const lensEvolve = await page.evaluate(() => window.__wb.info.structures.find(s => s.name === "lens").evolve);
  check(lensEvolve === "grow", `grow/shrink with a new name typed leaves the selected structure alone (lens: ${lensEvolve})`);
  await page.fill("#new-structure", "");

  // 2. Place a region: the lens init replaced by a circle drawn with the mouse, inside the
  // lens's own first shape, whatever the phantom's spec starts from (a circle in the rough
  // spec, an inset outline in the oracle's).
  const lensInit = await page.evaluate(() => {
    const st = window.__wb.info.structures.find(s => s.name === "lens");
    const sh = st.init[0] || {};
    if (sh.circle) { const [cx, cy, r] = sh.circle; return { kind: "circle", cx, cy, r: 0.7 * r }; }
    if (sh.rect) { const [x0, y0, x1, y1] = sh.rect; return { kind: "rect", cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, r: 0.35 * Math.min(x1 - x0, y1 - y0) }; }
    const pts = sh.polygon || [];
    const cx = pts.reduce((a, p) => a + p[0], 0) / pts.length, cy = pts.reduce((a, p) => a + p[1], 0) / pts.length;
    return { kind: "polygon", cx, cy, r: Math.min(...pts.map(p => Math.hypot(p[0] - cx, p[1] - cy))) * 0.7 };
  });
  const origin = await page.evaluate(() => window.__wb.info.origin);
  check(origin.init === "rough" && lensInit.kind === "circle", `the phantom session starts from the rough spec (init ${origin.init}; the lens from a ${lensInit.kind})`);
  check([lensInit.cx, lensInit.cy, lensInit.r].every(Number.isFinite) && lensInit.r >= 1, `a circle inside the lens's initial region: (${lensInit.cx.toFixed(1)}, ${lensInit.cy.toFixed(1)}), radius ${lensInit.r.toFixed(1)} px`);
  await page.selectOption("#structure", "lens");
  await page.check("input[name=evolve][value=grow]");
  await page.check("input[name=tool][value=circle]");
  const scr = async p => page.evaluate(([x, y]) => {
    const r = document.getElementById("image-canvas").getBoundingClientRect(), v = window.__wb.view;
    return [r.left + (x + 0.5) * v.s + v.x, r.top + (y + 0.5) * v.s + v.y];
  }, p);
  let a = await scr([lensInit.cx, lensInit.cy]), b = await scr([lensInit.cx + lensInit.r, lensInit.cy]);
  await page.mouse.move(a[0], a[1]); await page.mouse.down(); await page.mouse.move(b[0], b[1], { steps: 5 }); await page.mouse.up();
  await page.waitForFunction(() => { const st = window.__wb.info.structures.find(s => s.name === "lens"); return st.init.length === 1 && st.init[0].circle; }, null, { timeout: 10000 });
  check(true, "lens init region drawn as a circle (server accepted it)");

  // 3. Segment, watch the frames.
  await page.click("#btn-segment");
  await page.waitForFunction(() => window.__wb.lastDone, null, { timeout: 180000 });
  const done = await page.evaluate(() => window.__wb.lastDone);
  const framesSeen = await page.evaluate(() => window.__wb.frames);
  check(done.model === true, `segmented and model built (${done.seconds.toFixed(2)} s)`);
  check(framesSeen >= 1 && framesSeen === done.frames, `frames streamed: ${framesSeen} received, ${done.frames_per_second.toFixed(1)} frames/s on the server`);
  await page.waitForFunction(() => window.__wb.overlay && window.__wb.viewer && window.__wb.viewer.meshes.length >= 6, null, { timeout: 30000 });
  // The tissue cut off the outer wall came with the segmentation and is drawn: each end's
  // marker is white on the canvas, and not once the cuts are taken away; the legend shows.
  const cutsSeen = await page.evaluate(() => {
    const S = window.__wb, g = document.getElementById("image-canvas").getContext("2d");
    const cuts = S.cuts.globe_outer || [], ends = cuts.flatMap(c => c.ends);
    const at = () => ends.map(p => { const q = toScr(p), d = g.getImageData(Math.round(q[0]), Math.round(q[1]), 1, 1).data; return [d[0], d[1], d[2]].join(","); });
    S.draw(); const withCuts = at(), legend = !document.getElementById("cut-legend").hidden, text = document.getElementById("cut-legend").textContent.replace(/\s+/g, " ").trim();
    const kept = S.cuts; S.cuts = {}; S.draw(); const without = at(); S.cuts = kept; S.draw();
    return { n: cuts.length, local: cuts.filter(c => c.kind === "local" && c.ends.length === 2).length, withCuts, without, legend, text };
  });
  check(cutsSeen.n >= 1 && cutsSeen.local >= 1, `the outer wall's cuts came with the segmentation: ${cutsSeen.n}, ${cutsSeen.local} with two ends on the wall`);
  check(cutsSeen.withCuts.every(c => c === "255,255,255") && cutsSeen.without.every(c => c !== "255,255,255"),
    `each cut's ends drawn on the image (${cutsSeen.withCuts.length} markers; without the cuts the pixels are ${cutsSeen.without.slice(0, 3).join(" ")} …)`);
  check(cutsSeen.legend && /leaves and rejoins the wall/.test(cutsSeen.text), `the cut legend shows: "${cutsSeen.text}"`);
  if (shots) await shot(page, page, "workbench-segmented.png", 0.42);

  // 4. Feature points: one near the lens contour (snaps), one far (correction), drag.
  await page.selectOption("#feature-structure", "lens");
  await page.check("input[name=tool][value=point]");
  const contour = await page.evaluate(() => window.__wb.contours.lens[0].points);
  // The segmented lens's middle (its contour's centroid), far from the contour: where the
  // correction point goes and what the brush strokes point away from.
  const lensMid = (() => {
    let a = 0, x = 0, y = 0;
    for (let i = 0; i < contour.length; i++) {
      const p = contour[i], q = contour[(i + 1) % contour.length], c = p[0] * q[1] - q[0] * p[1];
      a += c; x += (p[0] + q[0]) * c; y += (p[1] + q[1]) * c;
    }
    return { cx: x / (3 * a), cy: y / (3 * a) };
  })();
  const nearest = Math.min(...contour.map(p => Math.hypot(p[0] - lensMid.cx, p[1] - lensMid.cy)));
  check(nearest > 20, `the segmented lens's middle (${lensMid.cx.toFixed(1)}, ${lensMid.cy.toFixed(1)}) lies ${nearest.toFixed(1)} px inside its contour`);
  const edits = [];
  const waitEdit = async n => { await page.waitForFunction(k => window.__wb.edits >= k, n, { timeout: 20000 }); return page.evaluate(() => window.__wb.lastEdit); };
  await page.evaluate(() => { window.__wb.edits = 0; });
  const near = contour[Math.floor(contour.length / 4)];
  a = await scr([near[0] + 2, near[1]]);
  await page.mouse.click(a[0], a[1]);
  let e = await waitEdit(1); edits.push(e);
  check(e.point && e.point.snapped === true && e.point.index === 0, `point 2 px from the contour snapped (moved ${e.point.distance_px.toFixed(2)} px onto it)`);
  a = await scr([lensMid.cx, lensMid.cy]);
  await page.mouse.click(a[0], a[1]);
  e = await waitEdit(2); edits.push(e);
  check(e.point && e.point.snapped === false, "point at the lens centre kept as a correction point");
  // Drag the correction point next to another contour point: it snaps.
  const other = contour[Math.floor(contour.length / 2)];
  b = await scr([other[0] + 1, other[1] - 1]);
  await page.mouse.move(a[0], a[1]); await page.mouse.down(); await page.mouse.move(b[0], b[1], { steps: 8 }); await page.mouse.up();
  e = await waitEdit(3); edits.push(e);
  check(e.point && e.point.snapped === true && e.point.index === 1, "dragged point snapped onto the contour");
  const drawn = await page.evaluate(() => window.__wb.overlay.manual.map(p => p.snapped));
  check(drawn.length === 2 && drawn.every(x => x), "overlay shows both points as snapped");
  // More edits for the timing table: move point 0 back and forth.
  for (let i = 0; i < 6; i++) {
    const q = contour[Math.floor(contour.length / 4) + (i % 2 ? 3 : 0)];
    const p0 = await page.evaluate(() => window.__wb.overlay.manual[0].position);
    const s0 = await scr(p0), s1 = await scr([q[0] + 1.5, q[1]]);
    await page.mouse.move(s0[0], s0[1]); await page.mouse.down(); await page.mouse.move(s1[0], s1[1], { steps: 3 }); await page.mouse.up();
    edits.push(await waitEdit(4 + i));
  }
  // After the incremental updates the 3D view must hold exactly the current surfaces: the
  // hashes of a full reply (no `have`) equal those of the meshes drawn, with the same data.
  const cmp = await page.evaluate(async () => {
    const r = await fetch(`/api/sessions/${window.__wb.id}/surfaces?format=bin&max_edge_mm=0.5`);
    const full = EyeGL.parseSurfaces(await r.arrayBuffer());
    const held = window.__wb.viewer.meshes;
    const same = full.length === held.length && full.every((f, i) => f.name === held[i].name && f.hash === held[i].hash
      && f.pos.length === held[i].pos.length && f.pos.every((v, k) => v === held[i].pos[k]) && f.idx.length === held[i].idx.length);
    return { same, names: full.map(f => f.name).join(", ") };
  });
  check(cmp.same, `3D view after the incremental edits equals a full reload of the surfaces (${cmp.names})`);
  // Axis: drag the posterior pole handle, then reset to the automatic axis.
  await page.check("input[name=tool][value=axis]");
  const ax = await page.evaluate(() => window.__wb.overlay.axis);
  // Five drags of the pole handle, to and fro, for the timing (one sample is all noise).
  const axisEdits = [];
  let nEdits = await page.evaluate(() => window.__wb.edits);
  let ax2 = null;
  for (let i = 0; i < 5; i++) {
    const from = (await page.evaluate(() => window.__wb.overlay.axis)).pole;
    const d = i % 2 ? -8 : 12;
    const s0 = await scr(from), s1 = await scr([from[0] + d, from[1] + d]);
    await page.mouse.move(s0[0], s0[1]); await page.mouse.down(); await page.mouse.move(s1[0], s1[1], { steps: 4 }); await page.mouse.up();
    axisEdits.push(await waitEdit(++nEdits));
    if (i === 0) ax2 = await page.evaluate(() => window.__wb.overlay.axis);
  }
  check(ax2.manual === true && Math.abs(ax2.angle_deg - ax.angle_deg) > 0.1, `axis dragged: ${ax.angle_deg.toFixed(2)}° -> ${ax2.angle_deg.toFixed(2)}° (set by the user)`);
  await page.click("#btn-reset-axis");
  const resetEdit = await waitEdit(++nEdits);
  const ax3 = await page.evaluate(() => window.__wb.overlay.axis);
  check(ax3.manual === false && Math.abs(ax3.angle_deg - ax.angle_deg) < 1e-9, "axis reset to the automatic one");
  // 4b. The scale: the table says which one it uses; a two-click scale bar sets the slide's
  // own; undo and redo (keyboard) bring each back; Esc cancels a polygon; channel preview.
  const caption = () => page.evaluate(() => document.getElementById("measurements-scale").textContent);
  const firstValue = () => page.evaluate(() => document.querySelector("#measurements tbody tr td:nth-child(2)").textContent);
  const cap0 = await caption(), val0 = await firstValue();
  check(/^scale [0-9.]+ px\/mm, from the equatorial circumference taken as [0-9.]+ mm \([0-9.]+ px on the slide\)$/.test(cap0),
    `measurements name their scale: "${cap0}"`);
  await page.check("input[name=tool][value=scalebar]");
  const bar0 = await scr([100, 100]), bar1 = await scr([300, 100]);
  await page.mouse.click(bar0[0], bar0[1]);
  page.once("dialog", d => d.accept("10"));
  await page.mouse.click(bar1[0], bar1[1]);
  try {
    await page.waitForFunction(() => document.getElementById("measurements-scale").textContent.includes("px/mm, as given"), null, { timeout: 20000 });
  } catch (e) {
    fail("the scale bar did not set the scale: " + JSON.stringify(await page.evaluate(() => ({ caption: document.getElementById("measurements-scale").textContent, messages: document.getElementById("messages").textContent, bar: window.__wb.scaleBar, undo: window.__wb.undo.length }))));
  }
  const val1 = await firstValue();
  const given = Number(/scale ([0-9.]+) px\/mm, as given/.exec(await caption())[1]);
  check(Math.abs(given / 20 - 1) < 0.01, `a 200 px scale bar (clicked to the screen pixel) of 10 mm set ${given} px/mm`);
  check(val1 !== val0, `the measurements follow it: ${await page.evaluate(() => document.querySelector("#measurements tbody tr td").textContent)} ${val0} -> ${val1} mm`);
  await page.evaluate(() => document.activeElement && document.activeElement.blur());
  await page.keyboard.press("Control+z");
  await page.waitForFunction(c => document.getElementById("measurements-scale").textContent === c, cap0, { timeout: 20000 });
  check((await firstValue()) === val0, "Ctrl+Z undid the scale: the measurements are back");
  await page.keyboard.press("Control+Shift+z");
  await page.waitForFunction(() => document.getElementById("measurements-scale").textContent.includes("as given"), null, { timeout: 20000 });
  check((await firstValue()) === val1, "Ctrl+Shift+Z redid it");
  await page.click("#btn-undo");
  await page.waitForFunction(c => document.getElementById("measurements-scale").textContent === c, cap0, { timeout: 20000 });
  // An error stays until the next edit succeeds.
  await page.fill("#scale-value", "0");
  await page.click("#btn-scale");
  const errs = await page.evaluate(() => document.querySelectorAll("#messages .err").length);
  await page.selectOption("#scale-method", "circumference");
  await page.fill("#scale-value", "74.5");
  await page.click("#btn-scale");
  await page.waitForFunction(() => document.getElementById("measurements-scale").textContent.includes("taken as 74.5 mm"), null, { timeout: 20000 });
  check(errs >= 1 && (await page.evaluate(() => document.querySelectorAll("#messages .err").length)) === 0,
    `an error (${errs}) is shown until the next edit succeeds, then cleared`);
  await page.click("#btn-undo");
  await page.waitForFunction(c => document.getElementById("measurements-scale").textContent === c, cap0, { timeout: 20000 });
  await page.check("input[name=tool][value=polygon]");
  for (const q of [[120, 120], [180, 130]]) { const t = await scr(q); await page.mouse.click(t[0], t[1]); }
  const drawing = await page.evaluate(() => window.__wb.poly.length);
  await page.keyboard.press("Escape");
  check(drawing === 2 && (await page.evaluate(() => window.__wb.poly.length)) === 0, "Esc cancelled a polygon being drawn");
  await page.selectOption("#view-channel", "lab_b");
  await page.waitForFunction(() => window.__wb.channelImg && window.__wb.channelImg.naturalWidth === window.__wb.img.width, null, { timeout: 20000 });
  await page.fill("#view-opacity", "30");
  await page.dispatchEvent("#view-opacity", "input");
  const px = await page.evaluate(() => {
    const c = document.getElementById("image-canvas"), v = window.__wb.view;
    const d = c.getContext("2d").getImageData(Math.round(6.5 * v.s + v.x), Math.round(6.5 * v.s + v.y), 1, 1).data; return [d[0], d[1], d[2]];
  });
  check(px[0] === px[1] && px[1] === px[2], `the lab_b channel is shown in grey (pixel ${px.join(",")} near the image's corner)`);
  await page.selectOption("#view-channel", "");
  await page.fill("#view-opacity", "100");
  await page.dispatchEvent("#view-opacity", "input");
  // 4c. Hand corrections of the lens: a brush stroke outward across its rim grows it, Ctrl+Z
  // takes it back; a dragged stretch of contour, Undo; then the lens segmented again alone.
  await page.selectOption("#structure", "lens");
  const lensNow = () => page.evaluate(() => JSON.stringify(window.__wb.contours.lens));
  const lensArea = () => page.evaluate(() => window.__wb.contours.lens.reduce((a, c) => {
    let s = 0; const p = c.points; for (let i = 0; i < p.length; i++) { const q = p[(i + 1) % p.length]; s += p[i][0] * q[1] - q[0] * p[i][1]; } return a + s / 2; }, 0));
  const lens0 = await lensNow(), area0 = await lensArea();
  const rim = contour[Math.floor(contour.length / 3)];
  const rl = Math.hypot(rim[0] - lensMid.cx, rim[1] - lensMid.cy), dir = [(rim[0] - lensMid.cx) / rl, (rim[1] - lensMid.cy) / rl];
  await page.check("input[name=tool][value=brush]");
  await page.fill("#brush-radius", "5");
  let k0 = await page.evaluate(() => window.__wb.edits);
  let s0 = await scr(rim), s1 = await scr([rim[0] + 8 * dir[0], rim[1] + 8 * dir[1]]);
  await page.mouse.move(s0[0], s0[1]); await page.mouse.down(); await page.mouse.move(s1[0], s1[1], { steps: 6 }); await page.mouse.up();
  const brushEdit = await waitEdit(k0 + 1);
  const area1 = await lensArea();
  check(area1 > area0 + 30, `a brush stroke across the lens's rim painted it: ${area0.toFixed(0)} -> ${area1.toFixed(0)} px² (${brushEdit.total_ms.toFixed(0)} ms to the redrawn 3D)`);
  await page.evaluate(() => document.activeElement && document.activeElement.blur());
  await page.keyboard.press("Control+z");
  await page.waitForFunction(l => JSON.stringify(window.__wb.contours.lens) === l, lens0, { timeout: 20000 });
  check(true, "Ctrl+Z took the stroke back: the lens contour is the segmented one again");
  await page.check("input[name=tool][value=contour]");
  await page.fill("#brush-radius", "12");
  k0 = await page.evaluate(() => window.__wb.edits);
  s0 = await scr(rim); s1 = await scr([rim[0] - 3 * dir[0], rim[1] - 3 * dir[1]]);
  await page.mouse.move(s0[0], s0[1]); await page.mouse.down(); await page.mouse.move(s1[0], s1[1], { steps: 4 }); await page.mouse.up();
  await waitEdit(k0 + 1);
  const area2 = await lensArea();
  check(area2 < area0 - 5, `a stretch of the lens's contour dragged inward: ${area0.toFixed(0)} -> ${area2.toFixed(0)} px²`);
  await page.click("#btn-undo");
  await page.waitForFunction(l => JSON.stringify(window.__wb.contours.lens) === l, lens0, { timeout: 20000 });
  await page.evaluate(() => { window.__wb.lastDone = null; });
  await page.click("#btn-segment-one");
  await page.waitForFunction(() => window.__wb.lastDone, null, { timeout: 120000 });
  const again = await page.evaluate(() => window.__wb.lastDone);
  check(again.model === true && (await lensNow()) === lens0 && (await page.evaluate(() => Object.keys(window.__wb.contours).length)) === 5,
    `"Segment selected" segmented the lens again alone (${again.seconds.toFixed(2)} s), the other four kept`);
  await page.check("input[name=tool][value=point]");
  if (shots) {
    // Zoom on the lens with the points.
    await page.evaluate(([x, y]) => {
      const c = document.getElementById("image-canvas"), S = window.__wb, s = 3;
      S.view = { s, x: c.clientWidth / 2 - (x + 0.5) * s, y: c.clientHeight / 2 - (y + 0.5) * s }; S.draw ? S.draw() : null;
      c.dispatchEvent(new WheelEvent("wheel", { deltaY: 0, clientX: c.getBoundingClientRect().left + c.clientWidth / 2, clientY: c.getBoundingClientRect().top + c.clientHeight / 2 }));
    }, [near[0], near[1]]);
    await shot(page, page.locator("#center"), "workbench-features.png", 0.45);
  }

  // 5. The 3D canvas has drawn pixels (not the clear colour).
  const lit = await page.evaluate(() => {
    const v = window.__wb.viewer; v.draw();
    const gl = v.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const d = new Uint8Array(w * h * 4); gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, d); let n = 0;
    for (let i = 0; i < d.length; i += 4) if (Math.abs(d[i] - 28) + Math.abs(d[i + 1] - 36) + Math.abs(d[i + 2] - 38) > 30) n++;
    return { n, total: w * h };
  });
  check(lit.n > 0.05 * lit.total, `3D canvas drawn: ${lit.n} of ${lit.total} pixels differ from the background`);
  if (shots) await shot(page, page.locator("#right"), "workbench-3d.png", 0.8);
  check((await page.locator("#measurements tbody tr").count()) >= 10, "measurements table filled");

  // 5b. Mesh the model (coarse), see the per-tissue quality table, download files. The
  // axisymmetric section: the rough start's iris on this phantom has a boundary the splines
  // cannot follow (its raster outline is used), and revolved at 1 mm that is about 3 million
  // elements, beyond the workbench's limit; 3D meshing is tested on the schematic eye
  // (tests/api/mesh.rs).
  await page.fill("#mesh-size", "1.0");
  await page.selectOption("#mesh-dim", "2");
  await page.click("#btn-mesh");
  try {
    await page.waitForFunction(() => window.__wb.mesh, null, { timeout: 120000 });
  } catch (e) {
    fail("the model was not meshed: " + await page.evaluate(() => document.getElementById("mesh-text").textContent));
  }
  const meshInfo = await page.evaluate(() => ({ n: window.__wb.mesh.report.tissues.length, elements: window.__wb.mesh.report.elements,
    rows: [...document.querySelectorAll("#mesh-quality tbody tr")].map(tr => tr.cells[0].textContent),
    below10: [...document.querySelectorAll("#mesh-quality tbody tr")].map(tr => tr.cells[4].textContent),
    red: [...document.querySelectorAll("#mesh-quality tbody td.out")].length,
    redWanted: window.__wb.mesh.report.tissues.concat([window.__wb.mesh.report.total])
      .map(t => (t.min_angle_deg < 5) + (t.worst_scaled_jacobian < 0.1) + (t.inverted > 0)).reduce((a, b) => a + b, 0),
    links: [...document.querySelectorAll("#mesh-files a")].map(a => a.download) }));
  check(meshInfo.n === 7 && meshInfo.rows.length === 8 && meshInfo.rows[7] === "all", `meshed: ${meshInfo.elements} elements, quality table shows ${meshInfo.n} tissues and the total`);
  check(meshInfo.below10.every(c => c.endsWith(" %")), `quality table shows the share below 10°: ${meshInfo.below10.join(", ")}`);
  check(meshInfo.red === meshInfo.redWanted, `red cells (${meshInfo.red}) exactly where a bound is broken (below 5°, scaled Jacobian below 0.1, inverted: ${meshInfo.redWanted})`);
  check(["mesh.msh", "mesh.vtu", "mesh.inp", "quality.json"].every(f => meshInfo.links.includes(f)) && !meshInfo.links.includes("mesh.feb"),
    `download links for mesh.msh, .vtu, .inp and quality.json, and no FEBio file in 2D (${meshInfo.links.join(", ")})`);
  const [qdl] = await Promise.all([page.waitForEvent("download"), page.click("#mesh-files a[download='quality.json']")]);
  const qpath = path.join(work, "quality.json"); await qdl.saveAs(qpath);
  const qual = JSON.parse(fs.readFileSync(qpath, "utf8"));
  check(qual.report.tissues.length === 7 && qual.report.elements === meshInfo.elements, "downloaded quality.json is the report shown");
  const [mdl] = await Promise.all([page.waitForEvent("download"), page.click("#mesh-files a[download='mesh.msh']")]);
  const mpath = path.join(work, "mesh.msh"); await mdl.saveAs(mpath);
  check(fs.readFileSync(mpath, "utf8").startsWith("$MeshFormat\n4.1"), "downloaded mesh.msh is a Gmsh 4.1 file");

  // 6. Save, download model.json, compare with `eyeforge build`.
  await page.fill("#save-dir", "session");
  await page.click("#btn-save");
  await page.waitForFunction(() => document.getElementById("save-text").textContent.includes("saved"), null, { timeout: 20000 });
  const [dl] = await Promise.all([page.waitForEvent("download"), page.click("#dl-model")]);
  const got = path.join(work, "downloaded-model.json");
  await dl.saveAs(got);
  execFileSync(bin, ["build", path.join(work, "session/spec.toml"), "--out", path.join(work, "build"), "--quiet"], { stdio: "inherit" });
  const want = fs.readFileSync(path.join(work, "build/model.json"));
  check(Buffer.compare(fs.readFileSync(got), want) === 0, `downloaded model.json equals eyeforge build's (${want.length} bytes)`);
  for (const f of ["lens.stl", "sclera.obj", "cornea.ply"]) {
    const [sdl] = await Promise.all([page.waitForEvent("download"), page.click(`#dl-surfaces a[download="${f}"]`)]);
    const sgot = path.join(work, "downloaded-" + f); await sdl.saveAs(sgot);
    const swant = fs.readFileSync(path.join(work, "build/surfaces", f));
    check(Buffer.compare(fs.readFileSync(sgot), swant) === 0, `downloaded ${f} equals eyeforge build's surfaces/${f} (${swant.length} bytes)`);
  }

  // 7. Reopen the saved session in a second tab (a separate session).
  const page2 = await ctx.newPage();
  await page2.goto(`${base}/?token=${token}`);
  await page2.waitForSelector("body[data-ready='1']");
  await page2.selectOption("#file-list", "session/spec.toml");
  await page2.click("#btn-open");
  await page2.waitForFunction(() => window.__wb.img && window.__wb.info.features === 2, null, { timeout: 30000 });
  const ids = [await page.evaluate(() => window.__wb.id), await page2.evaluate(() => window.__wb.id)];
  check(ids[0] !== ids[1], "second tab reopened the saved session as a separate session with its 2 feature points");

  // 8. Upload an image in the second tab: a new session with no structures yet.
  await page2.setInputFiles("#upload", path.join(work, "session/slice.png"));
  await page2.waitForFunction(() => window.__wb.info && window.__wb.info.origin.kind === "upload" && window.__wb.img, null, { timeout: 30000 });
  check((await page2.evaluate(() => window.__wb.info.structures.length)) === 0, "uploaded image opened as a new session");
  // 8a. One click proposes every structure from the image alone.
  await page2.click("#btn-auto");
  await page2.waitForFunction(() => window.__wb.info.structures.length === 5, null, { timeout: 30000 });
  check(true, `"Find structures" proposed ${await page2.evaluate(() => window.__wb.info.structures.map(s => s.name).join(", "))}`);
  await page2.click("#btn-segment");
  await page2.waitForFunction(() => window.__wb.lastDone, null, { timeout: 180000 });
  const auto = await page2.evaluate(() => window.__wb.lastDone);
  check(auto.model === true, `segmented from the one click (${auto.seconds.toFixed(2)} s) and the model built` + (auto.model_error ? ": " + auto.model_error : ""));

  // 8b. A reload keeps the session: its address names it, and its segmentation comes back
  // without segmenting again.
  const before = await page.evaluate(() => ({ id: window.__wb.id, n: Object.keys(window.__wb.contours).length }));
  await page.reload();
  await page.waitForSelector("body[data-ready='1']");
  const after = await page.evaluate(() => ({ id: window.__wb.id, n: Object.keys(window.__wb.contours).length, running: !!window.__wb.running, url: location.hash }));
  check(after.id === before.id && after.n === before.n && after.n > 0 && !after.running,
    `a reload reopened session ${String(after.id).slice(0, 8)} (${after.url}) with its ${after.n} segmented structures, without segmenting again`);

  // 8c. The session list (autosaves) reopens the first tab's session in the second tab.
  await page2.focus("#session-list");
  await page2.waitForFunction(id => [...document.querySelectorAll("#session-list option")].some(o => o.value === id), before.id, { timeout: 10000 });
  await page2.selectOption("#session-list", before.id);
  await page2.waitForFunction(id => window.__wb.id === id && Object.keys(window.__wb.contours).length > 0 && window.__wb.img, before.id, { timeout: 30000 });
  check(true, `the session list reopened session ${before.id.slice(0, 8)} in the second tab with its segmentation`);

  let simFps = NaN, held = null, simSetupMs = NaN;
  {
  // 9. The live lens, in a third tab on the Navarro schematic eye: start the simulation, drag a
  // vertex with the mouse, release. (The phantom's segmented lens is deformed the same way,
  // but its simplified surface has a wide held equator and does not settle as cleanly.)
  const page = await ctx.newPage();
  await page.goto(`${base}/?token=${token}`);
  await page.waitForSelector("body[data-ready='1']");
  await page.selectOption("#schematic-eye", "navarro");
  await page.click("#btn-schematic");
  await page.waitForFunction(() => window.__wb.info && window.__wb.info.model && window.__wb.viewer.meshes.length >= 6, null, { timeout: 30000 });
  await page.locator("#sim-canvas").scrollIntoViewIfNeeded();
  const tSim = Date.now();
  await page.click("#btn-sim");
  await page.waitForFunction(() => window.__wb.sim && window.__wb.simViewer.meshes.length === 1, null, { timeout: 60000 });
  simSetupMs = Date.now() - tSim;
  const simPixels = () => page.evaluate(() => {
    const v = window.__wb.simViewer; v.draw();
    const gl = v.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const d = new Uint8Array(w * h * 4); gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, d);
    return Array.from(d.filter((_, i) => i % 4 !== 3));
  });
  await page.locator("#sim-canvas").scrollIntoViewIfNeeded();
  await page.waitForTimeout(200);
  const before = await simPixels();
  // The free vertex nearest the camera, near the middle of the view.
  const grab = await page.evaluate(() => {
    const S = window.__wb, v = S.simViewer, m = v.meshes[0], c = document.getElementById("sim-canvas"), r = c.getBoundingClientRect();
    let best = null;
    for (let i = 0; i < m.pos.length / 3; i++) {
      if (S.sim.fixed.has(i)) continue;
      const q = v.project([m.pos[3 * i], m.pos[3 * i + 1], m.pos[3 * i + 2]]);
      if (q[0] < 40 || q[1] < 40 || q[0] > c.clientWidth - 40 || q[1] > c.clientHeight - 40) continue;
      if (!best || q[2] < best.w) best = { i, x: r.left + q[0], y: r.top + q[1], w: q[2] };
    }
    return best;
  });
  check(grab !== null, `a free lens vertex (${grab && grab.i}) lies under the mouse`);
  const f0 = await page.evaluate(() => window.__wb.sim.frames);
  await page.mouse.move(grab.x, grab.y); await page.mouse.down();
  // The vertex taken (the free one nearest the camera under the mouse).
  grab.i = await page.evaluate(() => window.__wb.simDrag && window.__wb.simDrag.i);
  check(grab.i !== null, `mouse down took lens vertex ${grab.i}`);
  const tDrag = Date.now();
  // About half a millimetre (a large drag can snap the spring surface into another
  // equilibrium, which Reset undoes; a moderate one relaxes back).
  for (let k = 1; k <= 6; k++) { await page.mouse.move(grab.x + 2.5 * k, grab.y - 1.5 * k); await page.waitForTimeout(30); }
  try {
    await page.waitForFunction(i => { const l = window.__wb.sim.last; return l && l.held === i && l.max_displacement_mm > 0.2; }, grab.i, { timeout: 30000 });
  } catch (e) {
    const st = await page.evaluate(() => { const l = window.__wb.sim.last; return { held: l.held, t: l.t_ms, max: l.max_displacement_mm, error: l.error, frames: window.__wb.sim.frames, sent: window.__wb.sim.sent, target: window.__wb.simDrag && window.__wb.simDrag.target, msgs: document.getElementById("messages").textContent }; });
    const at = await page.evaluate(([x, y]) => { const el = document.elementFromPoint(x, y); const r = document.getElementById("sim-canvas").getBoundingClientRect(); return { el: el && (el.id || el.tagName), rect: [r.left, r.top, r.width, r.height], pick: window.__wb.simViewer.pick(window.__wb.sim.info.tissue, x - r.left, y - r.top, 12), vh: innerHeight }; }, [grab.x, grab.y]);
    fail("the dragged vertex did not move: " + JSON.stringify(st) + " " + JSON.stringify(grab) + " " + JSON.stringify(at));
  }
  await page.waitForTimeout(500);
  held = await page.evaluate(() => ({ last: window.__wb.sim.last, frames: window.__wb.sim.frames, target: window.__wb.simDrag && window.__wb.simDrag.target }));
  simFps = (held.frames - f0) / ((Date.now() - tDrag) / 1000);
  const heldPos = held.last.positions.slice(3 * grab.i, 3 * grab.i + 3);
  check(Math.hypot(...heldPos.map((v, k) => v - held.target[k])) < 1e-3, `dragged vertex follows the mouse (${held.last.max_displacement_mm.toFixed(3)} mm from rest)`);
  const moved = await page.evaluate(() => { const S = window.__wb, p = S.sim.last.positions, r = S.sim.rest; let n = 0; for (let i = 0; i < r.length / 3; i++) if (Math.hypot(p[3 * i] - r[3 * i], p[3 * i + 1] - r[3 * i + 1], p[3 * i + 2] - r[3 * i + 2]) > 0.01) n++; return n; });
  check(moved > 5, `${moved} vertices of the surface follow it`);
  const after = await simPixels();
  let changed = 0; for (let k = 0; k < before.length; k += 3) if (Math.abs(before[k] - after[k]) + Math.abs(before[k + 1] - after[k + 1]) + Math.abs(before[k + 2] - after[k + 2]) > 30) changed++;
  check(changed > 100, `simulation canvas changed under the drag (${changed} pixels), ${simFps.toFixed(1)} frames/s received, server ${held.last.frames_per_second.toFixed(1)} frames/s at ${held.last.real_time_factor.toFixed(2)}x real time`);
  if (shots) await shot(page, page.locator("#right"), "workbench-live-lens.png", 0.8);
  await page.mouse.up();
  await page.waitForFunction(() => { const l = window.__wb.sim.last; return l.held === null && l.resting; }, null, { timeout: 60000 });
  const rested = await page.evaluate(() => window.__wb.sim.last);
  check(rested.max_displacement_mm < 0.25 * held.last.max_displacement_mm, `released: the lens relaxed to ${rested.max_displacement_mm.toFixed(4)} mm and the stream paused`);

  }
  check(errors.length === 0, "no JavaScript errors" + (errors.length ? ": " + errors.join("; ") : ""));
  const col = k => edits.map(x => x[k]);
  console.log("\nfeature-point edits (n = " + edits.length + "), milliseconds, median [min, max]:");
  console.log("| step | median | min | max |\n|---|---|---|---|");
  for (const [k, label] of [["server_ms", "server: snap + model rebuild + overlay"], ["overlay_ms", "round trip until the spline overlay is drawn"], ["total_ms", "round trip until the 3D surfaces are redrawn"], ["fetch_ms", "  of which: surfaces request"], ["parse_ms", "  of which: parse"], ["upload_draw_ms", "  of which: upload, normals, draw (to gl.finish)"], ["bytes", "surfaces payload, bytes"], ["wire_bytes", "  sent over the wire (gzip), bytes"], ["sent", "tissues sent again (of 7)"]]) {
    const xs = col(k);
    const d = k.endsWith("bytes") || k === "sent" ? 0 : 1;
    console.log(`| ${label} | ${median(xs).toFixed(d)} | ${Math.min(...xs).toFixed(d)} | ${Math.max(...xs).toFixed(d)} |`);
  }
  const res = await page.evaluate(() => performance.getEntriesByType("resource").filter(e => e.name.includes("/surfaces")).map(e => ({ wait: e.responseStart - e.requestStart, download: e.responseEnd - e.responseStart, sent: e.encodedBodySize, decoded: e.decodedBodySize })));
  if (res.length) console.log(`surfaces requests (n = ${res.length}): waiting for the first byte ${median(res.map(r => r.wait)).toFixed(1)} ms, download ${median(res.map(r => r.download)).toFixed(1)} ms, sent ${median(res.map(r => r.sent)).toFixed(0)} bytes gzip-compressed for ${median(res.map(r => r.decoded)).toFixed(0)} (medians)`);
  const axisTotal = axisEdits.map(e => e.total_ms), axisServer = axisEdits.map(e => e.server_ms);
  console.log(`axis drag to the redrawn 3D (n = ${axisEdits.length}): median ${median(axisTotal).toFixed(0)} ms [${Math.min(...axisTotal).toFixed(0)}, ${Math.max(...axisTotal).toFixed(0)}] (server median ${median(axisServer).toFixed(0)} ms; overlay drawn ${median(axisEdits.map(e => e.overlay_ms)).toFixed(0)} ms, surfaces request ${median(axisEdits.map(e => e.fetch_ms)).toFixed(0)} ms, parse ${median(axisEdits.map(e => e.parse_ms)).toFixed(0)} ms, upload and draw ${median(axisEdits.map(e => e.upload_draw_ms)).toFixed(0)} ms); Reset axis ${resetEdit.total_ms.toFixed(0)} ms (server ${resetEdit.server_ms.toFixed(0)} ms)`);
  console.log(`live-lens setup (Start simulation to the lens drawn): ${simSetupMs} ms`);
  console.log(`segmentation: ${done.frames} frames in ${done.seconds.toFixed(2)} s = ${done.frames_per_second.toFixed(1)} frames/s`);
  console.log(`live drag: ${simFps.toFixed(1)} frames/s received in the browser; server ${held.last.frames_per_second.toFixed(1)} frames/s, ${held.last.real_time_factor.toFixed(2)}x real time`);
  console.log("\ne2e PASSED");
}

main().then(() => { cleanup(); process.exit(0); }, e => fail(e.stack || String(e)));
