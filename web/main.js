// The page: flies a quadmppi Session step by step, draws it, and measures it.
//
// URL parameters run it without a person (web/test.sh does): preset, samples, backend
// (webgpu | cpu), wind, seed, duration (s), pace (real | fast), auto=1 to fly at once, and
// bench=1 for the benchmark. When an automatic flight or benchmark ends, its JSON is
// written into <pre id="result"> and the title ends in " done". The status line (#status)
// always says what the page is doing or waiting for, or the error that stopped it.
import init, { PresetPath, Session } from "./pkg/quadmppi_web.js";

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

function status(text, error = false) {
  $("status").textContent = text;
  $("status").classList.toggle("error", error);
}

const messageOf = (e) => String(e?.message ?? e);

// What the status line says while Session.start awaits each of its phases.
const PHASES = {
  adapter: "requesting a WebGPU adapter…",
  pipelines: "opening the GPU device and compiling the pipelines…",
};

// A duration the page's clock did not see pass is no measure: a one-shot headless page's
// virtual time stands still while a step runs, which read as 0.00 ms and an infinite rate.
const timed = (ms) => Number.isFinite(ms) && ms > 0;
const fixed = (x, digits, unit) => (Number.isFinite(x) ? `${x.toFixed(digits)}${unit}` : "—");
const msText = (ms) => (timed(ms) ? fixed(ms, 2, " ms") : "—");
// Sample-steps a second, in millions, for K × N sample-steps in `ms`.
const rateText = (kn, ms) => (timed(ms) ? fixed((kn / ms) * 1e3 / 1e6, 1, " M") : "—");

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

/// The grid, the reference path and the caption; the flight draws over them.
function drawScene(path, view, trajectory) {
  const w = canvas.width, h = canvas.height;
  ctx.clearRect(0, 0, w, h);
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, w, h);
  // One metre's grid under the path.
  ctx.strokeStyle = "#eef1f5"; ctx.lineWidth = 1;
  const step = view.scale;
  for (let u = (w / 2) % step; u < w; u += step) { ctx.beginPath(); ctx.moveTo(u, 0); ctx.lineTo(u, h - PLOT_H); ctx.stroke(); }
  for (let v = ((h - PLOT_H) / 2) % step; v < h - PLOT_H; v += step) { ctx.beginPath(); ctx.moveTo(0, v); ctx.lineTo(w, v); ctx.stroke(); }
  polyline(path, 3, view, "#c5ccd6", 6);
  ctx.fillStyle = "#5f6b7a"; ctx.font = "13px system-ui, sans-serif";
  ctx.fillText(`${trajectory}, seen from above; the grid is 1 m`, 14, 20);
}

/// The error plot's axes, below the view, for a flight of `tEnd` seconds.
function drawAxes(tEnd) {
  const w = canvas.width, h = canvas.height;
  const top = h - PLOT_H + 14, bottom = h - 22, left = 52, right = w - 14;
  ctx.strokeStyle = "#d5dbe3"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.moveTo(left, top); ctx.lineTo(left, bottom); ctx.lineTo(right, bottom); ctx.stroke();
  ctx.fillStyle = "#5f6b7a"; ctx.font = "13px system-ui, sans-serif";
  ctx.fillText(`0 s`, left - 8, h - 6);
  ctx.fillText(`${tEnd.toFixed(0)} s`, right - 30, h - 6);
  return { top, bottom, left, right };
}

/// The path a flight of `c` would track, before it flies (so the page is never a blank
/// canvas while a backend starts), with the reference's start marked. A bad choice draws
/// nothing: the flight's start names it.
function preview(c) {
  let p;
  try {
    p = new PresetPath(c.preset, c.duration);
  } catch {
    return;
  }
  const path = p.path(), trajectory = p.trajectory;
  p.free();
  const view = viewOf(path);
  drawScene(path, view, trajectory);
  dot(path[0], path[1], view, "#2f9e44", 6);
  const a = drawAxes(c.duration);
  ctx.fillText("position error (m), once it flies", a.left + 6, a.top + 4);
}

function draw(s, f) {
  drawScene(f.path, f.view, s.trajectory);
  const best = s.best_rollouts();
  const per = 3 * (s.horizon + 1);
  for (let k = best.length / per - 1; k >= 0; k--) {
    polyline(best.subarray(k * per, (k + 1) * per), 3, f.view, "#e8590c", k === 0 ? 2.2 : 1.2, k === 0 ? 0.95 : 0.45);
  }
  polyline(f.track, 3, f.view, "#1f6feb", 2);
  const r = s.reference_position(), p = s.position();
  dot(r[0], r[1], f.view, "#2f9e44", 6);
  dot(p[0], p[1], f.view, "#1f6feb", 7);
  // The position error over time, below.
  const tEnd = s.steps * f.dt;
  const { top, bottom, left, right } = drawAxes(tEnd);
  const emax = Math.max(0.05, ...f.errors.slice(-2000).filter(Number.isFinite)) * 1.1;
  ctx.strokeStyle = "#1f6feb"; ctx.lineWidth = 1.5; ctx.beginPath();
  f.errors.forEach((e, i) => {
    const u = left + ((i + 1) * f.dt / tEnd) * (right - left), v = bottom - (e / emax) * (bottom - top);
    if (i === 0) ctx.moveTo(u, v); else ctx.lineTo(u, v);
  });
  ctx.stroke();
  ctx.fillStyle = "#5f6b7a";
  ctx.fillText(`position error (m), 0 to ${emax.toFixed(emax < 0.2 ? 3 : 2)}`, left + 6, top + 4);
}

function showStats(s, f) {
  const p = s.position(), r = s.reference_position();
  const err = Math.hypot(p[0] - r[0], p[1] - r[1], p[2] - r[2]);
  const ms = median(f.times.slice(-20));
  $("s-time").textContent = `${s.t_s.toFixed(1)} of ${(s.steps * f.dt).toFixed(0)} s`;
  $("s-error").textContent = fixed(100 * err, 1, " cm");
  $("s-rms").textContent = fixed(100 * s.rms_m, 1, " cm");
  $("s-step").textContent = msText(ms);
  $("s-rate").textContent = rateText(s.samples * s.horizon, ms);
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

/// Flies `c`, saying on the status line what it awaits and how it ended, its error included
/// (and rejects with it).
async function fly(c) {
  if (running) running.stop = true;
  const me = { stop: false };
  running = me;
  // A flight that a newer one replaced no longer speaks for the page.
  const tell = (text, error = false) => { if (running === me) status(text, error); };
  try {
    return await flyAs(me, tell, c);
  } catch (e) {
    tell(`error: ${messageOf(e)}`, true);
    throw e;
  } finally {
    if (running === me) running = null;
  }
}

/// The flight of `fly`, which `me.stop` stops; `tell` speaks while it is the page's flight.
async function flyAs(me, tell, c) {
  preview(c);
  tell(c.backend === "webgpu" ? PHASES.adapter : "starting the CPU backend…");
  const s = await Session.start(c.preset, c.samples, c.backend, c.wind, c.seed, c.duration, (phase) => tell(PHASES[phase] ?? phase));
  tell("first step…");
  const f = { path: s.path(), track: [], errors: [], times: [], dt: 0, view: null };
  f.view = viewOf(f.path);
  const t0 = performance.now();
  let going = true, i = 0;
  while (going && !me.stop) {
    const a = performance.now();
    going = await s.step(BEST, (performance.now() - t0) / 1e3);
    f.times.push(performance.now() - a);
    if (i === 0) tell("flying");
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
  // Stopped before its first step, the flight has nothing to draw over the preview.
  if (i > 0) { draw(s, f); showStats(s, f); }
  const summary = s.summary() ? JSON.parse(s.summary()) : null;
  if (summary?.diverged) tell(`diverged at ${s.t_s.toFixed(1)} s`);
  else if (summary) tell(`finished: ${s.t_s.toFixed(1)} s flown, RMS ${fixed(100 * s.rms_m, 1, " cm")}`);
  else tell(`stopped at ${s.t_s.toFixed(1)} s`);
  return {
    summary,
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
      const what = `benchmark, ${backend}, K = ${k}`;
      status(`${what}: ${backend === "webgpu" ? PHASES.adapter : "starting the CPU backend…"}`);
      let s;
      try {
        s = await Session.start("precise-circle", k, backend, 0, 0, 60, (phase) => status(`${what}: ${PHASES[phase] ?? phase}`));
      } catch (e) {
        rows.push({ backend, samples: k, error: messageOf(e) });
        continue;
      }
      status(`${what}: stepping…`);
      const times = [];
      for (let i = 0; i < 50; i++) {
        const a = performance.now();
        await s.step(0, 0);
        if (i >= 10) times.push(performance.now() - a);
      }
      const ms = median(times);
      rows.push({ backend, adapter: adapterOf(s), samples: k, horizon: s.horizon, ms_per_step_median: ms, sample_steps_per_s: timed(ms) ? (k * s.horizon) / ms * 1e3 : null });
      s.free();
      out.innerHTML = "<table><tr><th>backend</th><th>K</th><th>ms/step</th><th>M sample-steps/s</th></tr>" +
        rows.map((r) => r.error ? `<tr><td>${r.backend}</td><td>${r.samples}</td><td colspan=2>${r.error}</td></tr>` :
          `<tr><td>${r.backend}</td><td>${r.samples}</td><td>${timed(r.ms_per_step_median) ? r.ms_per_step_median.toFixed(2) : "—"}</td><td>${r.sample_steps_per_s === null ? "—" : (r.sample_steps_per_s / 1e6).toFixed(1)}</td></tr>`).join("") + "</table>";
      await yieldNow();
    }
  }
  const failures = rows.filter((r) => r.error).length;
  status(failures ? `benchmark done; ${failures} of ${rows.length} failed (in the table)` : "benchmark done");
  return rows;
}

async function main() {
  const loaded = performance.now();
  status("loading the WebAssembly module…");
  await init().catch((e) => {
    status(`error: the WebAssembly module did not load: ${messageOf(e)}`, true);
    throw e;
  });
  const failed = (e) => status(`error: ${messageOf(e)}`, true);
  // A flight says its own error on the status line.
  const flown = () => {};
  // The controls show what the URL chose; one the visitor changes is theirs from then on.
  for (const id of ["preset", "samples", "backend", "wind", "pace"]) {
    if (params.has(id)) $(id).value = params.get(id);
    $(id).addEventListener("change", () => params.delete(id));
  }
  $("preset").addEventListener("change", () => { if (!running) preview(chosen()); });
  $("wind").oninput = () => { $("wind-out").textContent = `${$("wind").value} m/s`; };
  $("wind").oninput();
  // The path is drawn before anything is awaited that a slow or absent GPU can hold up.
  preview(chosen());
  let hasWebGpu = !!navigator.gpu;
  // Working before the adapter answers: the CPU backend needs none.
  $("start").onclick = () => fly(chosen()).catch(flown);
  $("stop").onclick = () => { if (running) running.stop = true; };
  $("bench-button").onclick = () =>
    bench(hasWebGpu ? ["webgpu", "cpu"] : ["cpu"], [500, 4096, 16384, 65536]).catch(failed);
  if (hasWebGpu) {
    status(PHASES.adapter);
    const a = await navigator.gpu.requestAdapter().catch(() => null);
    if (a?.info) webgpuName = [a.info.vendor, a.info.architecture].filter(Boolean).join(" ");
    hasWebGpu = !!a;
  }
  if (!hasWebGpu) {
    // A URL that asks for WebGPU still gets it, and the error that says why it cannot fly.
    const asked = params.get("backend") === "webgpu";
    if (!asked) $("backend").value = "cpu";
    $("backend").options[0].disabled = true;
    say(`${navigator.gpu ? "This browser's WebGPU found no adapter" : "This browser has no WebGPU"}: ` +
      (asked ? "choose the CPU backend (WebAssembly) to fly." : "the CPU backend (WebAssembly) flies."));
  }
  const ready_ms = performance.now() - loaded;
  if (params.get("bench") === "1") {
    const ks = (params.get("ks") ?? "500,4096,16384").split(",").map(Number);
    const backends = (params.get("backends") ?? (hasWebGpu ? "webgpu,cpu" : "cpu")).split(",");
    finish({ ready_ms, bench: await bench(backends, ks).catch((e) => { failed(e); return [{ error: messageOf(e) }]; }) });
  } else if (params.get("auto") === "1") {
    try {
      finish({ ready_ms, ...(await fly(chosen())) });
    } catch (e) {
      finish({ ready_ms, error: messageOf(e) });
    }
  } else {
    fly({ ...chosen(), backend: $("backend").value }).catch(flown);
  }
}

main();
