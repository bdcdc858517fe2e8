// The cell's HMI: what every page shares (navigation, the fault banner, the status line, a small
// SVG plot). No framework and nothing fetched from beyond the cell.
"use strict";
const cell = {};

cell.pages = [["/live", "Live"], ["/counters", "Counters"], ["/rejects", "Rejects & search"], ["/recipes", "Recipes"]];

cell.getJSON = async (url) => {
  const r = await fetch(url, { cache: "no-store" });
  const j = await r.json();
  if (!r.ok) throw new Error(j.error || r.statusText);
  return j;
};

cell.time = (unixS) => new Date(unixS * 1000).toLocaleString();
cell.esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c]));

cell.duration = (ms) => {
  const s = Math.max(0, Math.round(ms / 1000));
  if (s < 120) return s + " s";
  if (s < 7200) return Math.round(s / 60) + " min";
  return (s / 3600).toFixed(1) + " h";
};

cell.nav = () => {
  const nav = document.createElement("nav");
  for (const [href, name] of cell.pages) {
    const a = document.createElement("a");
    a.href = href;
    a.textContent = name;
    if (location.pathname === href) a.className = "here";
    nav.appendChild(a);
  }
  const name = document.createElement("span");
  name.className = "cell";
  name.id = "cellname";
  nav.appendChild(name);
  const banner = document.createElement("div");
  banner.id = "banner";
  const line = document.createElement("div");
  line.id = "statusline";
  document.body.prepend(nav, banner, line);
};

// The banner: every active fault, since when, and what to do about it.
cell.showStatus = (s) => {
  const banner = document.getElementById("banner");
  const faults = s.faults || [];
  banner.className = faults.length ? "on" : "";
  banner.innerHTML = faults.map((f) =>
    `<div class="fault" data-fault="${cell.esc(f.code)}" data-plc-code="${cell.esc(f.plc_code)}"><b>${cell.esc(f.title)}</b>
     <span class="code">(fault code ${cell.esc(f.plc_code)})</span>
     <span class="since">since ${new Date(f.since_unix_ms).toLocaleTimeString()} (${cell.duration(Date.now() - f.since_unix_ms)})</span>
     <div>${cell.esc(f.what_to_do)}</div></div>`).join("");
  document.getElementById("cellname").textContent = s.cell ? "cell " + s.cell : "";
  const plc = s.plc ? (s.plc.watchdog_expired ? '<span class="bad">heartbeat stopped</span>'
                       : s.plc.online ? '<span class="ok">online</span>' : "offline") + `, ${s.plc.connections} connection(s)` : "none";
  const mqtt = s.mqtt ? (s.mqtt.connected ? '<span class="ok">connected</span>' : '<span class="bad">disconnected</span>') + `, ${s.mqtt.queued} queued` : "none";
  // The pan/tilt head, as the PLC's inputs 82-88 show it (none: the cell has no head).
  const h = s.head;
  const head = h ? ` &middot; head <span id="head-state" data-state="${cell.esc(h.state)}"` +
    ` class="${h.state === "fault" ? "bad" : "ok"}">${cell.esc(h.state)}</span>` +
    ` pan ${h.pan_deg.toFixed(1)}&deg; tilt ${h.tilt_deg.toFixed(1)}&deg;` +
    (h.followed_sequence ? ` following result ${h.followed_sequence}` : "") : "";
  document.getElementById("statusline").innerHTML =
    `recipe <b id="active-recipe">${cell.esc(s.recipe || "-")}</b> &middot; ${s.running ? "running" : "stopped"}` +
    ` &middot; camera ${s.camera_ok ? '<span class="ok">ok</span>' : '<span class="bad">silent</span>'}` +
    ` &middot; PLC ${plc} &middot; MQTT ${mqtt}` + head +
    (s.safe_state ? ' &middot; <span class="bad">SAFE STATE: every part rejected</span>' : "") +
    ` &middot; ${(s.frame_rate_hz || 0).toFixed(1)} frames/s`;
};

cell.onStatus = [];
cell.pollStatus = async () => {
  try {
    const s = await cell.getJSON("/api/status");
    cell.status = s;
    cell.showStatus(s);
    for (const f of cell.onStatus) f(s);
  } catch (e) {
    // The pan/tilt head, as the PLC's inputs 82-88 show it (none: the cell has no head).
  const h = s.head;
  const head = h ? ` &middot; head <span id="head-state" data-state="${cell.esc(h.state)}"` +
    ` class="${h.state === "fault" ? "bad" : "ok"}">${cell.esc(h.state)}</span>` +
    ` pan ${h.pan_deg.toFixed(1)}&deg; tilt ${h.tilt_deg.toFixed(1)}&deg;` +
    (h.followed_sequence ? ` following result ${h.followed_sequence}` : "") : "";
  document.getElementById("statusline").innerHTML = '<span class="bad">cell not reachable: ' + cell.esc(e.message) + "</span>";
  }
  setTimeout(cell.pollStatus, 1000);
};

// A line plot into an <svg>: points [{x, y, data}], x in unix seconds; each point's data (an object)
// becomes its circle's data-* attributes, so what a point stands for can be read off the page.
// opts.marks [{x, label, data}]: vertical lines at events (a recipe switch).
cell.plot = (svg, points, opts) => {
  const W = +svg.getAttribute("width"), H = +svg.getAttribute("height");
  const L = 48, R = 10, T = 12, B = 28;
  const ns = "http://www.w3.org/2000/svg";
  svg.innerHTML = "";
  const add = (tag, attrs, text) => {
    const e = document.createElementNS(ns, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    svg.appendChild(e);
    return e;
  };
  if (!points.length) {
    add("text", { x: W / 2 - 40, y: H / 2 }, "no data yet");
    return;
  }
  const x0 = points[0].x, x1 = Math.max(points[points.length - 1].x, x0 + 1);
  const yMax = Math.max(opts.yMin || 0, ...points.map((p) => p.y)) || 1;
  const sx = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - R);
  const sy = (y) => H - B - (y / yMax) * (H - T - B);
  add("line", { x1: L, y1: H - B, x2: W - R, y2: H - B, stroke: "#374151" });
  add("line", { x1: L, y1: T, x2: L, y2: H - B, stroke: "#374151" });
  for (let i = 0; i <= 4; ++i) {
    const y = (yMax * i) / 4;
    add("line", { x1: L, y1: sy(y), x2: W - R, y2: sy(y), stroke: "#e5e7eb" });
    add("text", { x: 2, y: sy(y) + 4 }, opts.yFmt ? opts.yFmt(y) : y.toFixed(1));
  }
  for (let i = 0; i <= 3; ++i) {
    const x = x0 + ((x1 - x0) * i) / 3;
    add("text", { x: sx(x) - 24, y: H - 8 }, new Date(x * 1000).toLocaleTimeString());
  }
  add("polyline", { points: points.map((p) => sx(p.x) + "," + sy(p.y)).join(" "), fill: "none", stroke: "#b91c1c", "stroke-width": 2 });
  const dataAttrs = (d) => Object.fromEntries(Object.entries(d || {}).map(([k, v]) => ["data-" + k, v]));
  for (const m of opts.marks || []) {
    add("line", { x1: sx(m.x), y1: T, x2: sx(m.x), y2: H - B, stroke: "#2563eb", "stroke-dasharray": "4 3", class: "mark", ...dataAttrs(m.data) });
    add("text", { x: sx(m.x) + 3, y: T + 24, fill: "#2563eb" }, m.label);
  }
  for (const p of points) add("circle", { cx: sx(p.x), cy: sy(p.y), r: 2.5, fill: "#b91c1c", ...dataAttrs(p.data) });
  if (opts.label) add("text", { x: L + 6, y: T + 10 }, opts.label);
};

document.addEventListener("DOMContentLoaded", () => {
  cell.nav();
  cell.pollStatus();
});
