// xsycon view: draws the binary frames of /ws on a canvas and sends the controls back.
"use strict";
const $ = (id) => document.getElementById(id);
const PLOTS = [
  ["miss_rate", "miss rate (share of spawned)"],
  ["mean_latency", "time in system (ticks)"],
  ["service_throughput", "throughput (served per tick)"],
  ["coverage_entropy", "coverage entropy (nats)"],
];
const INFERNO = [[0, 0, 4], [40, 11, 84], [101, 21, 110], [159, 42, 99], [212, 72, 66], [245, 125, 21], [250, 193, 39], [252, 255, 164]];
let ws, frame = null, running = false, history = [], frames = 0, lastFpsAt = performance.now(), field = "de";
// Read-only access for tests and the console: the last frame and the metrics so far.
window.xsycon = { frame: () => frame, history: () => history, running: () => running };

function palette(v) { // v in 0..255 -> inferno colour
  const t = (v / 255) * (INFERNO.length - 1), i = Math.min(Math.floor(t), INFERNO.length - 2), f = t - i;
  const a = INFERNO[i], b = INFERNO[i + 1];
  return [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])];
}
const LUT = Array.from({ length: 256 }, (_, v) => palette(v));

function parse(buf) {
  const view = new DataView(buf), n = view.getUint32(0, true);
  const head = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  let off = 4 + n; const cells = head.w * head.h;
  const de = new Uint8Array(buf, off, cells); off += cells;
  const hz = new Uint8Array(buf, off, cells); off += cells;
  const flags = new Uint8Array(buf, off, cells); off += cells;
  off += (4 - (off % 4)) % 4;
  const carriers = new Float32Array(buf, off, head.carriers * 5); off += head.carriers * 20;
  const demands = new Float32Array(buf, off, head.demands * 4);
  return { head, de, hz, flags, carriers, demands };
}

function draw(f) {
  const c = $("world"), g = c.getContext("2d"), { w, h, min_px, min_py } = f.head;
  if (c.height !== Math.round((c.width * h) / w)) c.height = Math.round((c.width * h) / w); // the world's aspect
  const img = new ImageData(w, h), src = field === "de" ? f.de : f.hz;
  for (let r = 0; r < h; r++) for (let x = 0; x < w; x++) {
    const i = r * w + x, o = ((h - 1 - r) * w + x) * 4, fl = f.flags[i]; // row 0 is south: flip
    let rgb = LUT[src[i]];
    if (fl & 1) rgb = [70, 70, 78];
    if (fl & 2) rgb = [59, 79, 122];
    if (fl & 4) rgb = [60, 255, 60];
    if (fl & 8) rgb = [255, 60, 255];
    if (fl & 16) rgb = [140, 60, 140];
    img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
  }
  const off = new OffscreenCanvas(w, h); off.getContext("2d").putImageData(img, 0, 0);
  g.imageSmoothingEnabled = false; g.drawImage(off, 0, 0, c.width, c.height);
  const s = c.width / w, px = (x) => (x - min_px + 0.5) * s, py = (y) => (h - (y - min_py + 0.5)) * s;
  g.lineWidth = Math.max(1, s / 6);
  for (let k = 0; k < f.head.demands; k++) { // square; the fill shows the work remaining
    const x = px(f.demands[4 * k]), y = py(f.demands[4 * k + 1]), left = f.demands[4 * k + 2];
    g.strokeStyle = f.demands[4 * k + 3] > 0 ? "#ffdc00" : "#ff2828";
    g.strokeRect(x - s / 2, y - s / 2, s, s);
    g.fillStyle = g.strokeStyle; g.globalAlpha = 0.5; g.fillRect(x - s / 2, y + s / 2 - s * left, s, s * left); g.globalAlpha = 1;
  }
  const r = Math.max(2, s * 0.45);
  for (let k = 0; k < f.head.carriers; k++) { // a triangle pointing along the heading
    const x = px(f.carriers[5 * k]), y = py(f.carriers[5 * k + 1]), a = (f.carriers[5 * k + 2] * Math.PI) / 180;
    g.fillStyle = f.carriers[5 * k + 3] > 0 ? "#ff5a5a" : "#50dcff";
    g.beginPath();
    g.moveTo(x + r * Math.sin(a), y - r * Math.cos(a));
    g.lineTo(x + r * 0.6 * Math.sin(a + 2.4), y - r * 0.6 * Math.cos(a + 2.4));
    g.lineTo(x + r * 0.6 * Math.sin(a - 2.4), y - r * 0.6 * Math.cos(a - 2.4));
    g.fill();
  }
  if (f.head.wind) { // the wind as an arrow in the corner, length proportional to speed
    const [ux, uy] = f.head.wind, L = 120 * Math.hypot(ux, uy);
    g.strokeStyle = "#00bfff"; g.lineWidth = 3; g.beginPath();
    g.moveTo(40, 40); g.lineTo(40 + L * ux / (Math.hypot(ux, uy) || 1), 40 - L * uy / (Math.hypot(ux, uy) || 1)); g.stroke();
    g.fillStyle = "#00bfff"; g.fillText(`wind ${Math.hypot(ux, uy).toFixed(2)}`, 10, 20);
  }
  $("tick").textContent = f.head.tick;
  $("policy-now").textContent = f.head.policy + (f.head.done ? " (ended)" : "");
}

function plot() {
  for (const [key, label] of PLOTS) {
    const c = $("plot-" + key), g = c.getContext("2d");
    g.clearRect(0, 0, c.width, c.height);
    g.fillStyle = "#bbb"; g.fillText(label, 6, 12);
    const pts = history.filter((m) => m[key] >= 0);
    if (pts.length < 2) continue;
    const t0 = pts[0].tick, t1 = pts[pts.length - 1].tick || 1, vs = pts.map((m) => m[key]);
    const lo = Math.min(0, ...vs), hi = Math.max(...vs) || 1;
    g.strokeStyle = "#7fd"; g.beginPath();
    pts.forEach((m, i) => {
      const x = 30 + ((m.tick - t0) / Math.max(1, t1 - t0)) * (c.width - 36), y = c.height - 14 - ((m[key] - lo) / (hi - lo)) * (c.height - 30);
      i ? g.lineTo(x, y) : g.moveTo(x, y);
    });
    g.stroke();
    g.fillStyle = "#888"; g.fillText(hi.toPrecision(3), 2, 24); g.fillText(`tick ${t1}`, c.width - 70, c.height - 2);
  }
}

function send(msg) { ws.send(JSON.stringify(msg)); }
function params() {
  const p = {};
  for (const el of document.querySelectorAll("#sliders input")) p[el.name] = Number(el.value);
  p.beaconing = $("beaconing").checked;
  return p;
}
const ticksPerFrame = (v) => Math.max(1, Math.round(Math.pow(frameMax, v / 100)));
let frameMax = 2000;

function hello(h) {
  frameMax = h.max_ticks_per_frame;
  $("policy").innerHTML = h.policies.map((p) => `<option>${p}</option>`).join("");
  $("policy").value = h.policy;
  $("sliders").innerHTML = Object.entries(h.sliders).map(([k, s]) =>
    `<label>${k} <input type="range" name="${k}" id="slider-${k}" min="${s.min}" max="${s.max}" step="${s.step}" value="${s.value}"><span id="v-${k}">${s.value}</span></label>`).join("");
  for (const el of document.querySelectorAll("#sliders input")) el.oninput = () => { $("v-" + el.name).textContent = el.value; };
  $("beaconing").checked = h.beaconing;
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") {
      const m = JSON.parse(ev.data);
      if (m.type === "hello") hello(m);
      if (m.type === "error") $("status").textContent = m.message;
      return;
    }
    frame = parse(ev.data);
    if (history.length && frame.head.tick < history[history.length - 1].tick) history = [];
    history.push(frame.head.metrics);
    if (history.length > 4000) history = history.filter((_, i) => i % 2 === 0);
    frames++;
    requestAnimationFrame(() => { if (frame) { draw(frame); plot(); } });
    if (frame.head.done && running) toggleGo(false);
  };
  ws.onclose = () => { $("status").textContent = "disconnected from the server"; };
}

function toggleGo(on) {
  running = on; $("go").classList.toggle("on", on); $("go").textContent = on ? "stop" : "go";
  send({ cmd: "go", on });
}

function download(name, blob) {
  const a = document.createElement("a"); a.href = URL.createObjectURL(blob); a.download = name; a.click();
}

window.addEventListener("load", () => {
  const plots = $("plots");
  for (const [key] of PLOTS) plots.insertAdjacentHTML("beforeend", `<canvas id="plot-${key}" width="360" height="150"></canvas>`);
  connect();
  $("setup").onclick = () => { $("status").textContent = ""; history = []; if (running) toggleGo(false); send({ cmd: "setup", params: params(), policy: $("policy").value }); };
  $("go").onclick = () => toggleGo(!running);
  $("step").onclick = () => send({ cmd: "step" });
  $("speed").oninput = () => { const n = ticksPerFrame(Number($("speed").value)); $("speed-v").textContent = n; send({ cmd: "speed", ticks_per_frame: n }); };
  $("field").onchange = () => { field = $("field").value; if (frame) draw(frame); };
  $("policy").onchange = () => $("setup").onclick();
  $("world").onclick = (ev) => {
    if (!frame) return;
    const c = $("world"), rect = c.getBoundingClientRect(), { w, h, min_px, min_py } = frame.head;
    const col = Math.floor(((ev.clientX - rect.left) / rect.width) * w), row = Math.floor(((ev.clientY - rect.top) / rect.height) * h);
    send({ cmd: "beacon", x: min_px + col, y: min_py + (h - 1 - row), strength: Number($("beacon-strength").value) });
  };
  $("save-png").onclick = () => $("world").toBlob((b) => download(`xsycon_tick${frame ? frame.head.tick : 0}.png`, b));
  $("save-csv").onclick = () => {
    const keys = ["tick", ...PLOTS.map((p) => p[0])];
    const rows = [keys.join(","), ...history.map((m) => keys.map((k) => m[k]).join(","))];
    download("xsycon_metrics.csv", new Blob([rows.join("\n") + "\n"], { type: "text/csv" }));
  };
  setInterval(() => { const now = performance.now(); $("fps").textContent = `${Math.round((frames * 1000) / (now - lastFpsAt))} fps`; frames = 0; lastFpsAt = now; }, 1000);
});
