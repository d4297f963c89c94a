// Drives the page in headless Chromium (Debian's, through playwright-core): opens `url`,
// waits until the page says it is done, and prints one JSON line: the page's result, its
// console errors, its load time, the status lines it showed, its panel at the end and,
// with a third argument, the screenshot it wrote.
//   node drive.mjs URL TIMEOUT_S [SCREENSHOT.png] [--before-flight=SHOT.png] [--frozen-clock]
// --before-flight holds the page's WebGPU adapter back, as a slow GPU holds it, until the
// page has been shot waiting for it (the status it shows and the path it draws before the
// flight); then the page goes on. --frozen-clock stops performance.now, as the virtual
// time of a one-shot headless page stands still while a step runs.
// Every ~50 ms it reads the status line and the panel: `statuses` lists each status seen,
// in order, and `nonfinite` each panel text that showed "Infinity" or "NaN".
import { chromium } from "playwright-core";

const args = process.argv.slice(2);
const [url, timeoutS, shot] = args.filter((a) => !a.startsWith("--"));
const preflight = args.find((a) => a.startsWith("--before-flight="))?.split("=")[1];
const frozenClock = args.includes("--frozen-clock");
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: [
    "--no-sandbox",
    "--enable-unsafe-webgpu",
    "--enable-features=Vulkan",
    "--use-angle=vulkan",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
  ],
});
const consoleErrors = [];
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
try {
  const page = await browser.newPage({ viewport: { width: 1120, height: 800 } });
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(m.text()); });
  page.on("pageerror", (e) => consoleErrors.push(String(e)));
  if (frozenClock) {
    await page.addInitScript(() => {
      const now = performance.now();
      performance.now = () => now;
    });
  }
  if (preflight) {
    await page.addInitScript(() => {
      const gpu = navigator.gpu;
      if (!gpu) return;
      const request = gpu.requestAdapter.bind(gpu);
      let release;
      const held = new Promise((r) => { release = r; });
      window.__releaseAdapter = release;
      gpu.requestAdapter = (...args) => held.then(() => request(...args));
    });
  }
  const deadline = Date.now() + Number(timeoutS) * 1000;
  const started = Date.now();
  await page.goto(url, { waitUntil: "load" });
  const load_ms = Date.now() - started;
  const read = () => page.evaluate(() => ({
    title: document.title,
    status: document.getElementById("status")?.textContent ?? "",
    panel: document.querySelector("aside")?.innerText ?? "",
    step: document.getElementById("s-step")?.textContent ?? "",
    rate: document.getElementById("s-rate")?.textContent ?? "",
  }));
  const statuses = [], nonfinite = [];
  const note = (r) => {
    if (statuses.at(-1) !== r.status) statuses.push(r.status);
    if (/Infinity|NaN/.test(r.panel)) nonfinite.push(r.panel);
  };
  let preflight_status = null, last;
  if (preflight) {
    // The wasm module loads in well under a second: a minute without the wait is a failure.
    await page.waitForFunction(() => /adapter/.test(document.getElementById("status")?.textContent ?? ""),
      null, { timeout: Math.min(Number(timeoutS), 60) * 1000, polling: 50 });
    const r = await read();
    note(r);
    preflight_status = r.status;
    await page.screenshot({ path: preflight });
    await page.evaluate(() => window.__releaseAdapter());
  }
  for (;;) {
    const r = await read();
    note(r);
    last = r;
    if (r.title.endsWith(" done")) break;
    if (Date.now() > deadline) throw new Error(`the page was not done in ${timeoutS} s; its status: ${r.status}`);
    await sleep(50);
  }
  const result = JSON.parse(await page.textContent("#result"));
  if (shot) await page.screenshot({ path: shot });
  const panel = { step: last.step, rate: last.rate };
  console.log(JSON.stringify({ load_ms, console_errors: consoleErrors, result, statuses, nonfinite, preflight_status, panel }));
} catch (e) {
  console.log(JSON.stringify({ error: String(e), console_errors: consoleErrors }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
