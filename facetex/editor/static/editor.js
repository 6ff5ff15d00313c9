// facetex edit: the browser side. Image coordinates are (x, y) pixels, origin top-left, as in .tem files;
// the view maps them to the canvas as screen = image * zoom + offset.
"use strict";
const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const canvas = $("canvas"), ctx = canvas.getContext("2d");
const ed = {
  faces: [], current: -1, face: null, img: null, points: null, saved: null,
  zoom: 1, ox: 0, oy: 0, selected: new Set(), moved: new Set(), undo: [], redo: [],
  dirty: new Set(), drag: null, hover: -1,
};
window.editor = ed;  // for tests and the curious: ed.imageToScreen, ed.setView, ed.load

async function api(path, body) {
  const opts = body === undefined ? {} : { method: "POST", body: JSON.stringify(body),
    headers: { "Content-Type": "application/json" } };
  opts.headers = Object.assign(opts.headers || {}, { "X-Facetex-Token": token });
  const r = await fetch(path, opts);
  const data = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(data.error || r.statusText);
  return data;
}

function status(text) { $("status").textContent = text; }

ed.imageToScreen = (x, y) => [x * ed.zoom + ed.ox, y * ed.zoom + ed.oy];
ed.screenToImage = (sx, sy) => [(sx - ed.ox) / ed.zoom, (sy - ed.oy) / ed.zoom];
ed.setView = (zoom, ox, oy) => { ed.zoom = zoom; ed.ox = ox; ed.oy = oy; draw(); };

function resize() {
  const stage = $("stage");
  canvas.width = stage.clientWidth; canvas.height = stage.clientHeight;
  canvas.style.width = canvas.width + "px"; canvas.style.height = canvas.height + "px";
  draw();
}

function fit() {
  if (!ed.face) return;
  const z = Math.min(canvas.width / ed.face.width, canvas.height / ed.face.height) * 0.95;
  ed.setView(z, (canvas.width - ed.face.width * z) / 2, (canvas.height - ed.face.height * z) / 2);
}

function renderList() {
  const ul = $("faces"); ul.innerHTML = "";
  ed.faces.forEach((f, k) => {
    const li = document.createElement("li");
    if (k === ed.current) li.className = "current";
    const flag = f.flag != null ? `<span class="flag" title="expected error">${f.flag.toFixed(3)}</span>` : "";
    const state = ed.dirty.has(k) ? "unsaved" : (f.saved ? "saved" : "");
    li.innerHTML = `<img src="thumb/${k}?token=${token}" alt=""><span class="name">${f.name}<br>${flag} ` +
      `<span class="state">${state}</span></span>`;
    li.onclick = () => load(k);
    ul.appendChild(li);
  });
}

async function load(k) {
  if (k < 0 || k >= ed.faces.length) return;
  if (ed.current >= 0 && ed.dirty.has(ed.current) &&
      !confirm("This face has unsaved changes. Leave it without saving?")) return;
  ed.dirty.delete(ed.current);
  const face = await api(`api/face/${k}`);
  const img = new Image();
  await new Promise((ok, fail) => { img.onload = ok; img.onerror = fail; img.src = `image/${k}?token=${token}`; });
  Object.assign(ed, { current: k, face, img, points: face.points.map((p) => p.slice()),
    saved: face.points.map((p) => p.slice()), selected: new Set(), moved: new Set(), undo: [], redo: [] });
  $("title").textContent = face.name;
  const unsure = face.point_scores ? face.point_scores.filter((v) => v > UNSURE).length : 0;
  renderList(); fit();
  status(`${face.points.length} points${face.layout ? " · " + face.layout : ""}` +
         (unsure ? ` · ${unsure} unsure (magenta): check them first` : ""));
}
ed.load = load;

// Delineate's per-point uncertainty (inter-pupil distances): sure points red as ever, unsure ones
// magenta and larger-looking, so the eye goes to them first.
const UNSURE = 0.05;
function pointColour(i) {
  const s = ed.face.point_scores;
  return s && s[i] > UNSURE ? "#ff2bd6" : "#ff3b3b";
}
ed.pointColour = pointColour;

function draw() {
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!ed.face) return;
  ctx.setTransform(ed.zoom, 0, 0, ed.zoom, ed.ox, ed.oy);
  ctx.drawImage(ed.img, -0.5, -0.5);  // pixel centres at integer coordinates
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.lineWidth = 1.2; ctx.strokeStyle = "rgba(40,230,90,.9)";
  for (const line of ed.face.lines) {
    if (line.length < 2) continue;
    ctx.beginPath();
    line.forEach((i, n) => { const [x, y] = ed.imageToScreen(...ed.points[i]); n ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
    ctx.stroke();
  }
  const numbers = $("numbers").checked;
  ed.points.forEach(([px, py], i) => {
    const [x, y] = ed.imageToScreen(px, py);
    ctx.beginPath(); ctx.arc(x, y, ed.selected.has(i) ? 4.5 : 3, 0, 2 * Math.PI);
    ctx.fillStyle = ed.selected.has(i) ? "#ffd21f" : (ed.moved.has(i) ? "#3fa9ff" : pointColour(i));
    ctx.fill();
    if (numbers) { ctx.fillStyle = "#fff"; ctx.font = "10px sans-serif"; ctx.fillText(String(i), x + 4, y - 4); }
  });
  if (ed.drag && ed.drag.kind === "box") {
    const { x0, y0, x1, y1 } = ed.drag;
    ctx.strokeStyle = "#ffd21f"; ctx.setLineDash([4, 3]); ctx.strokeRect(x0, y0, x1 - x0, y1 - y0); ctx.setLineDash([]);
  }
}

function nearest(sx, sy, radius = 7) {
  let best = -1, bd = radius * radius;
  ed.points.forEach((p, i) => {
    const [x, y] = ed.imageToScreen(...p);
    const d = (x - sx) ** 2 + (y - sy) ** 2;
    if (d <= bd) { bd = d; best = i; }
  });
  return best;
}

function pos(ev) { const r = canvas.getBoundingClientRect(); return [ev.clientX - r.left, ev.clientY - r.top]; }

function snapshot() { ed.undo.push(ed.points.map((p) => p.slice())); ed.redo = []; }

function markDirty() { ed.dirty.add(ed.current); renderList(); }

canvas.addEventListener("mousedown", (ev) => {
  if (!ed.face) return;
  const [sx, sy] = pos(ev);
  const i = nearest(sx, sy);
  if (i >= 0 && ev.shiftKey) { ed.selected.has(i) ? ed.selected.delete(i) : ed.selected.add(i); draw(); return; }
  if (i >= 0) {
    if (!ed.selected.has(i)) ed.selected = new Set([i]);
    snapshot();
    ed.drag = { kind: "points", sx, sy, start: ed.points.map((p) => p.slice()), moved: false };
  } else if (ev.shiftKey) {
    ed.drag = { kind: "box", x0: sx, y0: sy, x1: sx, y1: sy };
  } else {
    ed.selected = new Set();
    ed.drag = { kind: "pan", sx, sy, ox: ed.ox, oy: ed.oy };
  }
  draw();
});

window.addEventListener("mousemove", (ev) => {
  const [sx, sy] = pos(ev);
  const d = ed.drag;
  if (d && d.kind === "points") {
    const dx = (sx - d.sx) / ed.zoom, dy = (sy - d.sy) / ed.zoom;
    const mirror = $("mirror").checked;
    for (const i of ed.selected) {
      ed.points[i] = [d.start[i][0] + dx, d.start[i][1] + dy];
      ed.moved.add(i);
      const j = ed.face.mirror[i];
      if (mirror && j !== i && !ed.selected.has(j)) {  // the partner moves as its mirror image
        ed.points[j] = [d.start[j][0] - dx, d.start[j][1] + dy]; ed.moved.add(j);
      }
    }
    d.moved = true; draw();
  } else if (d && d.kind === "pan") {
    ed.ox = d.ox + sx - d.sx; ed.oy = d.oy + sy - d.sy; draw();
  } else if (d && d.kind === "box") {
    d.x1 = sx; d.y1 = sy; draw();
  } else if (ed.face) {
    const i = nearest(sx, sy);
    const tip = $("tip");
    if (i >= 0) {
      const region = ed.face.regions[String(i)];
      tip.textContent = `point ${i}${region ? " · " + region : ""}`;
      tip.style.left = sx + 12 + "px"; tip.style.top = sy + 12 + "px"; tip.style.display = "block";
    } else tip.style.display = "none";
  }
});

window.addEventListener("mouseup", () => {
  const d = ed.drag; ed.drag = null;
  if (!d) return;
  if (d.kind === "points") { if (d.moved) markDirty(); else ed.undo.pop(); }
  if (d.kind === "box") {
    const [xa, xb] = [Math.min(d.x0, d.x1), Math.max(d.x0, d.x1)], [ya, yb] = [Math.min(d.y0, d.y1), Math.max(d.y0, d.y1)];
    ed.points.forEach((p, i) => { const [x, y] = ed.imageToScreen(...p); if (x >= xa && x <= xb && y >= ya && y <= yb) ed.selected.add(i); });
  }
  draw();
});

canvas.addEventListener("dblclick", (ev) => {  // a point's whole line(s), to move together
  const i = nearest(...pos(ev));
  if (i < 0) return;
  ed.selected = new Set([i]);
  for (const line of ed.face.lines) if (line.includes(i)) line.forEach((j) => ed.selected.add(j));
  draw();
});

canvas.addEventListener("wheel", (ev) => {
  ev.preventDefault();
  const [sx, sy] = pos(ev), f = Math.exp(-ev.deltaY * 0.0015);
  const [ix, iy] = ed.screenToImage(sx, sy);
  ed.zoom *= f; ed.ox = sx - ix * ed.zoom; ed.oy = sy - iy * ed.zoom; draw();
}, { passive: false });

function doUndo() { if (!ed.undo.length) return; ed.redo.push(ed.points); ed.points = ed.undo.pop(); markDirty(); draw(); }
function doRedo() { if (!ed.redo.length) return; ed.undo.push(ed.points); ed.points = ed.redo.pop(); markDirty(); draw(); }

async function save() {
  if (!ed.face) return;
  try {
    const r = await api(`api/save/${ed.current}`, { points: ed.points });
    ed.faces[ed.current].saved = r.saved; ed.dirty.delete(ed.current); ed.saved = ed.points.map((p) => p.slice());
    renderList(); status("saved");
  } catch (e) { status("not saved: " + e.message); }
}

async function refit() {
  if (!ed.face || !ed.moved.size) { status("move some points first: they stay, the rest follow"); return; }
  try {
    const r = await api(`api/refit/${ed.current}`, { points: ed.points, fixed: [...ed.moved] });
    snapshot(); ed.points = r.points; markDirty(); draw(); status(`re-fitted around ${ed.moved.size} points`);
  } catch (e) { status("re-fit failed: " + e.message); }
}

$("save").onclick = save; $("undo").onclick = doUndo; $("redo").onclick = doRedo; $("refit").onclick = refit;
$("fit").onclick = fit; $("numbers").onchange = draw;
window.addEventListener("keydown", (ev) => {
  const ctrl = ev.ctrlKey || ev.metaKey, k = ev.key.toLowerCase();
  if (ctrl && k === "s") { ev.preventDefault(); save(); }
  else if (ctrl && k === "z" && !ev.shiftKey) { ev.preventDefault(); doUndo(); }
  else if (ctrl && (k === "y" || (k === "z" && ev.shiftKey))) { ev.preventDefault(); doRedo(); }
  else if (!ctrl && k === "n") load(ed.current + 1);
  else if (!ctrl && k === "p") load(ed.current - 1);
  else if (!ctrl && k === "m") { $("mirror").checked = !$("mirror").checked; }
  else if (!ctrl && k === "r") refit();
  else if (!ctrl && k === "f") fit();
});
window.addEventListener("beforeunload", (ev) => { if (ed.dirty.size) { ev.preventDefault(); ev.returnValue = ""; } });
window.addEventListener("resize", resize);

(async () => {
  resize();
  try { ed.faces = await api("api/faces"); renderList(); if (ed.faces.length) await load(0); }
  catch (e) { status(e.message); }
  document.body.dataset.ready = "1";
})();
