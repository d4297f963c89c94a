// The page: flies a quadmppi Session step by step, draws it, and measures it.
//
// URL parameters run it without a person (web/test.sh does): preset, samples, backend
// (webgpu | cpu), wind, seed, duration (s), pace (real | fast), auto=1 to fly at once, and
// bench=1 for the benchmark. When an automatic flight or benchmark ends, its JSON is
// written into <pre id="result"> and the title ends in " done".
import init, { Session } from "./pkg/quadmppi_web.js";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const canvas = $("view");
const ctx = canvas.getContext("2d");
const BEST = 12;
const PLOT_H = 130;

let running = null; // { stop: bool } of the flight in progress
// WebGPU's adapter as the browser describes it (wgpu gets no name from it): vendor and
// architecture, e.g. "google swiftshader".
let webgpuName = "";
const adapterOf = (s) => (s.backend === "webgpu" ? s.adapter || webgpuName || "WebGPU" : s.adapter);

function say(text) {
  $("message").textContent = text;
}

function median(v) {
  const s = [...v].sort((a, b) => a - b);
  return s.length ? s[Math.floor(s.length / 2)] : NaN;
}

function finish(result) {
  $("result").textContent = JSON.stringify(result);
  document.title += " done";
}

/// The world-to-canvas map that fits `path` (x, y triples) in the top part of the canvas.
function viewOf(path) {
  let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (let i = 0; i < path.length; i += 3) {
    x0 = Math.min(x0, path[i]); x1 = Math.max(x1, path[i]);
    y0 = Math.min(y0, path[i + 1]); y1 = Math.max(y1, path[i + 1]);
  }
  const w = canvas.width, h = canvas.height - PLOT_H, pad = 40;
  const scale = Math.min((w - 2 * pad) / Math.max(x1 - x0, 1), (h - 2 * pad) / Math.max(y1 - y0, 1));
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  return { scale, map: (x, y) => [w / 2 + (x - cx) * scale, h / 2 - (y - cy) * scale] };
}

function polyline(points, stride, view, color, width, alpha = 1) {
  if (points.length < 2 * stride) return;
  ctx.strokeStyle = color; ctx.lineWidth = width; ctx.globalAlpha = alpha;
  ctx.beginPath();
  for (let i = 0; i + 1 < points.length; i += stride) {
    const [u, v] = view.map(points[i], points[i + 1]);
    if (i === 0) ctx.moveTo(u, v); else ctx.lineTo(u, v);
  }
  ctx.stroke();
  ctx.globalAlpha = 1;
}

function dot(x, y, view, color, r) {
  const [u, v] = view.map(x, y);
  ctx.fillStyle = color;
  ctx.beginPath(); ctx.arc(u, v, r, 0, 2 * Math.PI); ctx.fill();
}

function draw(s, f) {
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, w, h);
  // One metre's grid under the path.
  ctx.strokeStyle = "#eef1f5"; ctx.lineWidth = 1;
  const step = f.view.scale;
  for (let u = (w / 2) % step; u < w; u += step) { ctx.beginPath(); ctx.moveTo(u, 0); ctx.lineTo(u, h - PLOT_H); ctx.stroke(); }
  for (let v = ((h - PLOT_H) / 2) % step; v < h - PLOT_H; v += step) { ctx.beginPath(); ctx.moveTo(0, v); ctx.lineTo(w, v); ctx.stroke(); }
  polyline(f.path, 3, f.view, "#c5ccd6", 6);
  const best = s.best_rollouts();
  const per = 3 * (s.horizon + 1);
  for (let k = best.length / per - 1; k >= 0; k--) {
    polyline(best.subarray(k * per, (k + 1) * per), 3, f.view, "#e8590c", k === 0 ? 2.2 : 1.2, k === 0 ? 0.95 : 0.45);
  }
  polyline(f.track, 3, f.view, "#1f6feb", 2);
  const r = s.reference_position(), p = s.position();
  dot(r[0], r[1], f.view, "#2f9e44", 6);
  dot(p[0], p[1], f.view, "#1f6feb", 7);
  ctx.fillStyle = "#5f6b7a"; ctx.font = "13px system-ui, sans-serif";
  ctx.fillText(`${s.trajectory}, seen from above; the grid is 1 m`, 14, 20);
  // The position error over time, below.
  const top = h - PLOT_H + 14, bottom = h - 22, left = 52, right = w - 14;
  ctx.strokeStyle = "#d5dbe3"; ctx.beginPath(); ctx.moveTo(left, top); ctx.lineTo(left, bottom); ctx.lineTo(right, bottom); ctx.stroke();
  const emax = Math.max(0.05, ...f.errors.slice(-2000)) * 1.1;
  const tEnd = s.steps * f.dt;
  ctx.strokeStyle = "#1f6feb"; ctx.lineWidth = 1.5; ctx.beginPath();
  f.errors.forEach((e, i) => {
    const u = left + ((i + 1) * f.dt / tEnd) * (right - left), v = bottom - (e / emax) * (bottom - top);
    if (i === 0) ctx.moveTo(u, v); else ctx.lineTo(u, v);
  });
  ctx.stroke();
  ctx.fillStyle = "#5f6b7a";
  ctx.fillText(`position error (m), 0 to ${emax.toFixed(emax < 0.2 ? 3 : 2)}`, left + 6, top + 4);
  ctx.fillText(`0 s`, left - 8, h - 6);
  ctx.fillText(`${tEnd.toFixed(0)} s`, right - 30, h - 6);
}

function showStats(s, f) {
  const p = s.position(), r = s.reference_position();
  const err = Math.hypot(p[0] - r[0], p[1] - r[1], p[2] - r[2]);
  const ms = median(f.times.slice(-20));
  $("s-time").textContent = `${s.t_s.toFixed(1)} of ${(s.steps * f.dt).toFixed(0)} s`;
  $("s-error").textContent = `${(100 * err).toFixed(1)} cm`;
  $("s-rms").textContent = `${(100 * s.rms_m).toFixed(1)} cm`;
  $("s-step").textContent = `${ms.toFixed(2)} ms`;
  $("s-rate").textContent = `${(s.samples * s.horizon / ms * 1e3 / 1e6).toFixed(1)} M`;
  $("s-backend").textContent = `${s.backend}: ${adapterOf(s)}`;
}

function chosen() {
  return {
    preset: params.get("preset") ?? $("preset").value,
    samples: Number(params.get("samples") ?? $("samples").value),
    backend: params.get("backend") ?? $("backend").value,
    wind: Number(params.get("wind") ?? $("wind").value),
    seed: Number(params.get("seed") ?? 0),
    duration: Number(params.get("duration") ?? 400),
    pace: params.get("pace") ?? $("pace").value,
  };
}

const frame = () => new Promise((r) => requestAnimationFrame(() => r()));
const yieldNow = () => new Promise((r) => setTimeout(r, 0));

async function fly(c) {
  if (running) running.stop = true;
  const me = { stop: false };
  running = me;
  say("");
  const s = await Session.start(c.preset, c.samples, c.backend, c.wind, c.seed, c.duration);
  const f = { path: s.path(), track: [], errors: [], times: [], dt: 0, view: null };
  f.view = viewOf(f.path);
  const t0 = performance.now();
  let going = true, i = 0;
  while (going && !me.stop) {
    const a = performance.now();
    going = await s.step(BEST, (performance.now() - t0) / 1e3);
    f.times.push(performance.now() - a);
    i += 1;
    if (f.dt === 0) f.dt = s.t_s / i;
    const p = s.position(), r = s.reference_position();
    f.track.push(p[0], p[1], p[2]);
    f.errors.push(Math.hypot(p[0] - r[0], p[1] - r[1], p[2] - r[2]));
    if (c.pace === "fast") {
      if (i % 10 === 0 || !going) { draw(s, f); showStats(s, f); await yieldNow(); }
    } else {
      draw(s, f); showStats(s, f);
      // Real time: a step is dt of flight; wait for the wall clock to catch up.
      while ((performance.now() - t0) / 1e3 < s.t_s && !me.stop) await frame();
    }
  }
  draw(s, f); showStats(s, f);
  if (running === me) running = null;
  const summary = s.summary();
  return {
    summary: summary ? JSON.parse(summary) : null,
    stopped: me.stop,
    step_ms_median: median(f.times.slice(5)),
    steps: i,
    backend: s.backend,
    adapter: adapterOf(s),
  };
}

/// K × N / step time for each backend and K: 10 steps to warm, then 40 timed.
async function bench(backends, ks) {
  const rows = [];
  const out = $("bench");
  for (const backend of backends) {
    for (const k of ks) {
      let s;
      try {
        s = await Session.start("precise-circle", k, backend, 0, 0, 60);
      } catch (e) {
        rows.push({ backend, samples: k, error: String(e.message ?? e) });
        continue;
      }
      const times = [];
      for (let i = 0; i < 50; i++) {
        const a = performance.now();
        await s.step(0, 0);
        if (i >= 10) times.push(performance.now() - a);
      }
      const ms = median(times);
      rows.push({ backend, adapter: adapterOf(s), samples: k, horizon: s.horizon, ms_per_step_median: ms, sample_steps_per_s: (k * s.horizon) / ms * 1e3 });
      s.free();
      out.innerHTML = "<table><tr><th>backend</th><th>K</th><th>ms/step</th><th>M sample-steps/s</th></tr>" +
        rows.map((r) => r.error ? `<tr><td>${r.backend}</td><td>${r.samples}</td><td colspan=2>${r.error}</td></tr>` :
          `<tr><td>${r.backend}</td><td>${r.samples}</td><td>${r.ms_per_step_median.toFixed(2)}</td><td>${(r.sample_steps_per_s / 1e6).toFixed(1)}</td></tr>`).join("") + "</table>";
      await yieldNow();
    }
  }
  return rows;
}

async function main() {
  const loaded = performance.now();
  await init();
  const hasWebGpu = !!navigator.gpu;
  if (hasWebGpu) {
    const a = await navigator.gpu.requestAdapter();
    if (a?.info) webgpuName = [a.info.vendor, a.info.architecture].filter(Boolean).join(" ");
  }
  if (!hasWebGpu) {
    $("backend").value = "cpu";
    $("backend").options[0].disabled = true;
    say("This browser has no WebGPU: the CPU backend (WebAssembly) flies.");
  }
  // The controls show what the URL chose.
  for (const id of ["preset", "samples", "backend", "wind", "pace"]) {
    if (params.has(id)) $(id).value = params.get(id);
  }
  $("wind").oninput = () => { $("wind-out").textContent = `${$("wind").value} m/s`; };
  $("wind").oninput();
  $("start").onclick = () => fly(chosen()).catch((e) => say(String(e.message ?? e)));
  $("stop").onclick = () => { if (running) running.stop = true; };
  $("bench-button").onclick = () =>
    bench(hasWebGpu ? ["webgpu", "cpu"] : ["cpu"], [500, 4096, 16384, 65536]).catch((e) => say(String(e.message ?? e)));
  const ready_ms = performance.now() - loaded;
  if (params.get("bench") === "1") {
    const ks = (params.get("ks") ?? "500,4096,16384").split(",").map(Number);
    const backends = (params.get("backends") ?? (hasWebGpu ? "webgpu,cpu" : "cpu")).split(",");
    finish({ ready_ms, bench: await bench(backends, ks).catch((e) => [{ error: String(e.message ?? e) }]) });
  } else if (params.get("auto") === "1") {
    try {
      finish({ ready_ms, ...(await fly(chosen())) });
    } catch (e) {
      say(String(e.message ?? e));
      finish({ ready_ms, error: String(e.message ?? e) });
    }
  } else {
    fly({ ...chosen(), backend: $("backend").value }).catch((e) => say(String(e.message ?? e)));
  }
}

main();
