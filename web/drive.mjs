// Drives the page in headless Chromium (Debian's, through playwright-core): opens `url`,
// waits until the page says it is done, and prints one JSON line: the page's result, its
// console errors, its load time and, with a third argument, the screenshot it wrote.
//   node drive.mjs URL TIMEOUT_S [SCREENSHOT.png]
import { chromium } from "playwright-core";

const [url, timeoutS, shot] = process.argv.slice(2);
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
try {
  const page = await browser.newPage({ viewport: { width: 1120, height: 800 } });
  page.on("console", (m) => { if (m.type() === "error") consoleErrors.push(m.text()); });
  page.on("pageerror", (e) => consoleErrors.push(String(e)));
  const started = Date.now();
  await page.goto(url, { waitUntil: "load" });
  const load_ms = Date.now() - started;
  await page.waitForFunction(() => document.title.endsWith(" done"), null, {
    timeout: Number(timeoutS) * 1000,
    polling: 200,
  });
  const result = JSON.parse(await page.textContent("#result"));
  if (shot) await page.screenshot({ path: shot });
  console.log(JSON.stringify({ load_ms, console_errors: consoleErrors, result }));
} catch (e) {
  console.log(JSON.stringify({ error: String(e), console_errors: consoleErrors }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
