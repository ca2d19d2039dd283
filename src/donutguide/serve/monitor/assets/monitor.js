// donutguide monitor: the guide graph, corrections, RMS, frame and messages of one run.
// Data come pushed from /api/events (server-sent events): "frames" batches and "status".
"use strict";

const COLOURS = { c1: "#4fa3ff", c2: "#ff7b5c", bad: "#ff4d6d", dither: "#c58cff",
  settle: "rgba(255, 210, 80, 0.13)", grid: "#2a323b", ink: "#8a96a3", zero: "#46515c",
  snr: "#5fd38d", mass: "#e0c060" };
const MARGIN = { left: 52, right: 12, top: 10, bottom: 22 };
const view = { frames: [], status: null, hover: null, drawn: [], modeSet: false };
const $ = (id) => document.getElementById(id);

function choice() {
  const units = $("units").value === "arcsec" && view.status && view.status.plate_scale
    ? "arcsec" : "px";
  const xy = $("axes").value === "xy";
  return { units, scale: units === "arcsec" ? view.status.plate_scale : 1,
    keys: xy ? ["x", "y"] : ["ra", "dec"], names: xy ? ["x", "y"] : ["RA", "Dec"],
    minutes: Number($("window").value),
    fixed: $("yscale").value === "auto" ? null : Number($("yscale").value) };
}

function clock(t) {
  if (t === null || t === undefined) return "";
  if (t > 1e9) return new Date(t * 1000).toISOString().slice(11, 19);
  const s = Math.max(0, Math.round(t));
  const pad = (n) => String(n).padStart(2, "0");
  return `${Math.floor(s / 3600)}:${pad(Math.floor(s / 60) % 60)}:${pad(s % 60)}`;
}

function shown() {
  const frames = view.frames;
  if (!frames.length) return [];
  const { minutes } = choice();
  if (!minutes) return frames;
  const last = frames[frames.length - 1].t;
  return frames.filter((f) => f.t >= last - minutes * 60);
}

function prepare(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const width = canvas.clientWidth, height = canvas.clientHeight || canvas.height;
  if (canvas.width !== Math.round(width * ratio)) {
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
  }
  const g = canvas.getContext("2d");
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, width, height);
  return { g, width, height };
}

function niceStep(span) {
  const raw = span / 4, power = Math.pow(10, Math.floor(Math.log10(raw)));
  return [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw);
}

function frameBox(canvas, frames, lo, hi) {
  const { g, width, height } = prepare(canvas);
  const t0 = frames.length ? frames[0].t : 0;
  const t1 = frames.length > 1 ? frames[frames.length - 1].t : t0 + 1;
  const w = width - MARGIN.left - MARGIN.right, h = height - MARGIN.top - MARGIN.bottom;
  const box = { g, width, height, t0, t1, lo, hi,
    x: (t) => MARGIN.left + ((t - t0) / (t1 - t0 || 1)) * w,
    y: (v) => MARGIN.top + (1 - (v - lo) / (hi - lo)) * h };
  g.font = "11px system-ui, sans-serif";
  g.fillStyle = COLOURS.ink;
  g.strokeStyle = COLOURS.grid;
  g.lineWidth = 1;
  const step = niceStep(hi - lo);
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-12; v += step) {
    const y = box.y(v);
    g.strokeStyle = Math.abs(v) < step / 1e6 ? COLOURS.zero : COLOURS.grid;
    g.beginPath(); g.moveTo(MARGIN.left, y); g.lineTo(width - MARGIN.right, y); g.stroke();
    g.fillText(Number(v.toPrecision(3)).toString(), 4, y + 4);
  }
  const every = [10, 30, 60, 120, 300, 600, 900, 1800, 3600, 7200, 14400]
    .find((s) => s >= (t1 - t0) / 7) || 14400;
  for (let t = Math.ceil(t0 / every) * every; t <= t1; t += every) {
    const label = clock(t), half = g.measureText(label).width / 2;
    g.strokeStyle = COLOURS.grid;
    g.beginPath(); g.moveTo(box.x(t), MARGIN.top); g.lineTo(box.x(t), height - MARGIN.bottom);
    g.stroke();
    const x = Math.max(MARGIN.left + half, Math.min(box.x(t), width - MARGIN.right - half));
    g.fillText(label, x - half, height - 6);
  }
  return box;
}

function shade(box, frames) {
  const { g } = box;
  for (let k = 0; k < frames.length; k++) {
    const f = frames[k], next = frames[k + 1];
    if (f.settling) {
      g.fillStyle = COLOURS.settle;
      const x0 = box.x(f.t), x1 = next ? box.x(next.t) : x0 + 3;
      g.fillRect(x0, MARGIN.top, Math.max(x1 - x0, 1), box.height - MARGIN.top - MARGIN.bottom);
    }
    if (f.dither) {
      g.strokeStyle = COLOURS.dither;
      g.setLineDash([4, 3]);
      g.beginPath(); g.moveTo(box.x(f.t), MARGIN.top);
      g.lineTo(box.x(f.t), box.height - MARGIN.bottom); g.stroke();
      g.setLineDash([]);
    }
  }
}

function drawGraph() {
  const canvas = $("graph"), frames = shown(), c = choice();
  const values = frames.flatMap((f) => c.keys.map((k) => f[k])).filter((v) => v !== null);
  const reach = c.fixed || Math.max(0.5 * (c.units === "arcsec" ? c.scale : 1),
    ...values.map((v) => Math.abs(v * c.scale))) * 1.1;
  const box = frameBox(canvas, frames, -reach, reach);
  shade(box, frames);
  const { g } = box;
  $("name1").textContent = c.names[0];
  $("name2").textContent = c.names[1];
  $("yscale-unit").textContent = c.units;
  g.save();  // a fixed scale: what lies beyond it is clipped, and marked at the edge
  g.beginPath();
  g.rect(MARGIN.left, MARGIN.top, box.width - MARGIN.left - MARGIN.right,
    box.height - MARGIN.top - MARGIN.bottom);
  g.clip();
  let points = 0, beyond = 0;
  c.keys.forEach((key, axis) => {
    const colour = axis ? COLOURS.c2 : COLOURS.c1;
    g.strokeStyle = colour; g.fillStyle = colour; g.lineWidth = 1.5;
    g.beginPath();
    let open = false;
    for (const f of frames) {
      if (f.refused || f[key] === null) { open = false; continue; }
      const x = box.x(f.t), y = box.y(f[key] * c.scale);
      if (open) g.lineTo(x, y); else g.moveTo(x, y);
      open = true;
    }
    g.stroke();
    for (const f of frames) {
      if (f.refused || f[key] === null) continue;
      const x = box.x(f.t), y = box.y(f[key] * c.scale);
      if (f.used) g.fillRect(x - 1.5, y - 1.5, 3, 3); else g.strokeRect(x - 2, y - 2, 4, 4);
      points += 1;
      if (Math.abs(f[key] * c.scale) > reach) {
        const edge = f[key] > 0 ? MARGIN.top : box.height - MARGIN.bottom, down = f[key] > 0;
        g.beginPath(); g.moveTo(x, edge); g.lineTo(x - 4, edge + (down ? 7 : -7));
        g.lineTo(x + 4, edge + (down ? 7 : -7)); g.closePath(); g.fill();
        beyond += 1;
      }
    }
  });
  g.restore();
  g.fillStyle = COLOURS.bad;
  const bottom = box.height - MARGIN.bottom;
  for (const f of frames.filter((f) => f.refused)) {
    const x = box.x(f.t);
    g.beginPath(); g.moveTo(x, bottom - 10); g.lineTo(x - 4, bottom - 2);
    g.lineTo(x + 4, bottom - 2); g.closePath(); g.fill();
  }
  g.fillStyle = COLOURS.ink;
  g.fillText(`${c.names.join(" / ")} (${c.units})`, MARGIN.left + 4, MARGIN.top + 10);
  canvas.dataset.points = String(points);
  canvas.dataset.reach = String(reach);
  canvas.dataset.beyond = String(beyond);
  canvas.dataset.label = `${c.names.join(" / ")} (${c.units})`;
  view.drawn = frames.map((f) => ({ f, x: box.x(f.t) }));
}

function drawPulses() {
  const canvas = $("pulses"), frames = shown();
  const reach = Math.max(10, ...frames.flatMap((f) => [Math.abs(f.ra_ms), Math.abs(f.dec_ms),
    Math.abs(f.ra_requested_ms || 0), Math.abs(f.dec_requested_ms || 0)]));
  canvas.dataset.reach = String(reach * 1.1);
  const box = frameBox(canvas, frames, -reach * 1.1, reach * 1.1);
  shade(box, frames);
  const { g } = box;
  const bar = Math.max(1, Math.min(6, (box.x(box.t1) - box.x(box.t0)) / (frames.length * 2.5)));
  const zero = box.y(0);
  frames.forEach((f) => {
    [["ra_ms", COLOURS.c1, -bar], ["dec_ms", COLOURS.c2, 0]].forEach(([key, colour, dx]) => {
      if (!f[key]) return;
      g.fillStyle = colour;
      const y = box.y(f[key]);
      g.fillRect(box.x(f.t) + dx, Math.min(y, zero), bar, Math.abs(y - zero) || 1);
    });
  });
  g.fillStyle = COLOURS.ink;
  g.fillText("RA / Dec pulses, ms (+W / +N)", MARGIN.left + 4, MARGIN.top + 10);
}

function trace(box, frames, values, colour, y) {
  // one value a frame (null: a gap) as a line; returns the points drawn
  const { g } = box;
  g.strokeStyle = colour; g.lineWidth = 1.5; g.beginPath();
  let open = false, points = 0;
  values.forEach((v, k) => {
    if (v === null) { open = false; return; }
    const x = box.x(frames[k].t);
    if (open) g.lineTo(x, y(v)); else g.moveTo(x, y(v));
    open = true;
    points += 1;
  });
  g.stroke();
  return points;
}

function drawQuality() {
  const canvas = $("quality"), frames = shown();
  const snr = frames.map((f) => (f.snr === undefined ? null : f.snr));
  const mass = frames.map((f) => (f.mass === undefined ? null : f.mass));
  const top = Math.max(10, ...snr.filter((v) => v !== null)) * 1.1;
  const massTop = Math.max(1.2, ...mass.filter((v) => v !== null)) * 1.05;
  const box = frameBox(canvas, frames, 0, top);
  shade(box, frames);
  const { g } = box;
  const points = trace(box, frames, snr, COLOURS.snr, box.y) +
    trace(box, frames, mass, COLOURS.mass, (v) => box.y((v / massTop) * top));
  g.fillStyle = COLOURS.snr; g.fillText("SNR (left scale)", MARGIN.left + 4, MARGIN.top + 10);
  g.fillStyle = COLOURS.mass;
  g.fillText(`star mass (0 to ${massTop.toFixed(2)} full height)`, MARGIN.left + 120,
    MARGIN.top + 10);
  canvas.dataset.points = String(points);
}

function drawTrend() {
  const frames = shown().filter((f) => f.rotation !== null || f.scale !== null);
  $("trend-box").hidden = frames.length === 0;
  if (!frames.length) return;
  const rotation = frames.map((f) => f.rotation).filter((v) => v !== null);
  const ppm = frames.map((f) => (f.scale === null ? null : (f.scale - 1) * 1e6));
  const reach = Math.max(1e-3, ...rotation.map(Math.abs)) * 1.1;
  const box = frameBox($("trend"), frames, -reach, reach);
  const { g } = box;
  const line = (values, colour, y) => trace(box, frames, values, colour, y);
  line(frames.map((f) => f.rotation), COLOURS.c1, box.y);
  const spread = Math.max(1, ...ppm.filter((v) => v !== null).map(Math.abs)) * 1.1;
  line(ppm, COLOURS.c2, (v) => box.y((v / spread) * reach));
  g.fillStyle = COLOURS.c1; g.fillText("rotation (deg)", MARGIN.left + 4, MARGIN.top + 10);
  g.fillStyle = COLOURS.c2;
  g.fillText(`scale − 1 (±${spread.toPrecision(2)} ppm full height)`, MARGIN.left + 110,
    MARGIN.top + 10);
}

function format(v, c) {
  return v === null || v === undefined ? "–" : (v * c.scale).toFixed(c.units === "px" ? 3 : 2);
}

function showStatus() {
  const s = view.status, c = choice();
  if (!view.modeSet) {
    view.modeSet = true;
    if (s.mode === "replay") $("window").value = "0";
    $("units").querySelector("[value=arcsec]").disabled = !s.plate_scale;
  }
  $("state").textContent = s.state_label;
  $("state").className = s.state_label;
  $("mount").textContent = s.mount;
  $("mount").className = s.mount;
  $("frames").textContent = String(s.frames);
  $("refused").textContent = s.refused ? `(${s.refused} refused)` : "";
  $("mode").textContent = s.mode === "replay" ? "from the log" : "live";
  $("title").textContent = s.title + (s.dropped ? ` — ${s.dropped} events not shown` : "");
  $("rms-unit").textContent = `(${c.units}, ${c.keys[0] === "x" ? "x / y" : "RA / Dec"})`;
  $("rms").rows[1].cells[0].textContent = c.names[0];
  $("rms").rows[2].cells[0].textContent = c.names[1];
  for (const span of ["all", "recent"]) {
    const r = s.rms[span], total = c.keys[0] === "x" ? "total_xy" : "total";
    $(`rms-${span}-ra`).textContent = format(r[c.keys[0]], c);
    $(`rms-${span}-dec`).textContent = format(r[c.keys[1]], c);
    $(`rms-${span}-total`).textContent = format(r[total], c);
  }
  showMessages(s.messages);
  showFrame(s);
}

function showMessages(messages) {
  const list = $("messages");
  list.replaceChildren(...messages.slice().reverse().map((m) => {
    const item = document.createElement("li"), time = document.createElement("time");
    item.className = m.level;
    time.textContent = m.wall ? new Date(m.wall * 1000).toISOString().slice(11, 19) : "";
    item.append(time, m.text);
    return item;
  }));
}

function svg(name, attributes) {
  const node = document.createElementNS("http://www.w3.org/2000/svg", name);
  for (const [k, v] of Object.entries(attributes)) node.setAttribute(k, v);
  return node;
}

function showFrame(s) {
  const image = $("frame");
  if (s.preview && image.dataset.frame !== String(s.preview)) {
    image.src = `api/frame.png?i=${s.preview}`;
    image.dataset.frame = String(s.preview);
    image.hidden = false;
    $("no-frame").hidden = true;
  }
  const ref = s.reference, overlay = $("overlay");
  const last = view.frames.findLast((f) => !f.refused && f.x !== null);
  const pictured = s.preview ? view.frames[s.preview - 1] : null;
  const what = pictured ? `#${pictured.n} ${pictured.file} at ${clock(pictured.t)}` : "";
  $("thumb-title").textContent = pictured ? `Latest frame (#${pictured.n})` : "Latest frame";
  if (!ref) {
    overlay.replaceChildren();
    $("frame-note").textContent = pictured ? `the latest frame: ${what}` : "";
    return;
  }
  const [h, w] = ref.shape, r = Math.max(w, h) / 45;
  overlay.setAttribute("viewBox", `0 0 ${w} ${h}`);
  const marks = ref.stars.map(([x, y]) => svg("circle", { cx: x, cy: y, r, fill: "none",
    stroke: "#5fd38d", "stroke-width": r / 5 }));
  const [lx, ly] = ref.lock;
  marks.push(svg("path", { d: `M${lx - 2 * r} ${ly}h${4 * r}M${lx} ${ly - 2 * r}v${4 * r}`,
    stroke: "#ffd250", "stroke-width": r / 4 }));
  if (last && last.x !== null) {
    marks.push(svg("circle", { cx: lx + last.x, cy: ly + last.y, r: r / 2, fill: "#ff7b5c" }));
  }
  overlay.replaceChildren(...marks);
  $("frame-note").textContent = (pictured ? `the latest frame: ${what}. ` : "") +
    `Marked on it: green, the bright stars of the reference ${ref.file} (${ref.source}); ` +
    "yellow, the guide point; red, where the stars are now.";
}

function tip(event) {
  const rect = event.target.getBoundingClientRect(), x = event.clientX - rect.left;
  let best = null;
  for (const d of view.drawn) if (!best || Math.abs(d.x - x) < Math.abs(best.x - x)) best = d;
  const box = $("tip");
  if (!best || Math.abs(best.x - x) > 8) { box.hidden = true; return; }
  const f = best.f, c = choice();
  const lines = [`#${f.n} ${f.file} at ${clock(f.t)} (${f.state})`];
  if (f.x !== null) {
    lines.push(`${c.names[0]} ${format(f[c.keys[0]], c)}, ${c.names[1]} ` +
      `${format(f[c.keys[1]], c)} ${c.units}`);
  }
  lines.push(`pulses: RA ${f.ra_ms.toFixed(0)} ms, Dec ${f.dec_ms.toFixed(0)} ms`);
  if (f.snr !== null && f.snr !== undefined) {
    lines.push(`SNR ${f.snr.toFixed(1)}` +
      (f.mass === null || f.mass === undefined ? "" : `, star mass ${f.mass.toFixed(2)}`));
  }
  if (f.refused) lines.push(`refused: ${f.reason}`);
  else if (!f.used) lines.push(`not used: ${f.reason}`);
  if (f.settling) lines.push("settling");
  box.textContent = lines.join("\n");
  box.style.whiteSpace = "pre-line";
  box.hidden = false;
  const host = $("plots").getBoundingClientRect();
  box.style.left = `${Math.min(event.clientX - host.left + 12, host.width - 300)}px`;
  box.style.top = `${event.clientY - host.top + 12}px`;
}

let pending = false;
function redraw() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(() => {
    pending = false;
    if (view.status) showStatus();
    drawGraph();
    drawPulses();
    drawQuality();
    drawTrend();
  });
}

function connect() {
  const source = new EventSource("api/events");
  source.addEventListener("frames", (event) => {
    const batch = JSON.parse(event.data), known = view.frames.length;
    view.frames.push(...batch.filter((f) => f.i > known));
    redraw();
  });
  source.addEventListener("status", (event) => {
    view.status = JSON.parse(event.data);
    if (view.status.last < view.frames.length) {  // a new run behind the same address
      source.close();
      view.frames = [];
      connect();
    }
    redraw();
  });
  source.onopen = () => { $("link").textContent = "connected"; $("link").className = "live"; };
  source.onerror = () => {
    $("link").textContent = "connection lost: retrying";
    $("link").className = "";
  };
}

for (const id of ["axes", "units", "window", "yscale"]) $(id).addEventListener("change", redraw);
for (const id of ["graph", "pulses", "quality"]) {
  $(id).addEventListener("mousemove", tip);
  $(id).addEventListener("mouseleave", () => { $("tip").hidden = true; });
}
window.addEventListener("resize", redraw);
connect();
