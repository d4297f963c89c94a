#!/usr/bin/env bash
# The page in a real browser: builds it (web/build.sh), serves web/ on 127.0.0.1, and drives
# Debian's headless Chromium (playwright-core) through three runs:
#   - the circle, 10 s, K = 500, seed 0, on WebGPU (SwiftShader where there is no GPU) and
#     on the wasm CPU backend: each RMS within 5 % of the native CPU backend's flight of
#     the same scenario (`quadmppi fly`), no console error, the page loaded in under 2 s,
#     and a screenshot with the path, the track and the rollouts drawn (check_screenshot.py);
#     its status line never empty, ending "finished", and no Infinity or NaN in its panel;
#   - a short flight with the WebGPU adapter held back, as a slow GPU holds it, and a clock
#     that does not advance: while it waits the status names the adapter and the canvas
#     shows the path it will fly; its step time and rate read "—", not 0 ms and Infinity;
#   - one shot of headless Chromium with a virtual time budget (`--virtual-time-budget`),
#     on the CPU and on WebGPU: a status, and no 0.00 ms step, Infinity or NaN in the panel;
#   - the benchmark (K × N / step time for both backends) beside the native bench, printed.
# Needs chromium, node with npm, the wasm32 target and wasm-bindgen-cli (see build.sh);
# QUADMPPI_BIN names the native binary (default: the root's target/release/quadmppi). Writes the
# screenshots and results into web/test-out/.
set -euo pipefail
cd "$(dirname "$0")"
root_target=$(cargo metadata --manifest-path ../Cargo.toml --format-version 1 --no-deps |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
bin="${QUADMPPI_BIN:-$root_target/release/quadmppi}"
for tool in chromium node npm python3 "$bin"; do
  command -v "$tool" >/dev/null 2>&1 || [ -x "$tool" ] || {
    echo "web/test.sh: $tool is missing" >&2
    exit 1
  }
done
./build.sh
npm install --no-audit --no-fund --loglevel=error
out=test-out
rm -rf "$out"
mkdir -p "$out"

port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
python3 -m http.server "$port" --bind 127.0.0.1 >"$out/server.log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
for _ in $(seq 50); do
  python3 -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$port/index.html')" 2>/dev/null && break
  sleep 0.1
done

native=$("$bin" fly --trajectory circle --duration 10 --samples 500 --seed 0 --backend cpu --json)
echo "$native" >"$out/native.json"
wasm_bytes=$(stat -c %s pkg/quadmppi_web_bg.wasm)
js_bytes=$(stat -c %s pkg/quadmppi_web.js)
echo "bundle: $wasm_bytes bytes of wasm, $js_bytes of JavaScript"

for backend in webgpu cpu; do
  url="http://127.0.0.1:$port/index.html?auto=1&preset=circle&samples=500&seed=0&duration=10&pace=fast&backend=$backend"
  node drive.mjs "$url" 600 "$out/circle-$backend.png" >"$out/circle-$backend.json"
  python3 - "$out/circle-$backend.json" "$out/native.json" "$backend" "$wasm_bytes" <<'PY'
import json, sys
page = json.load(open(sys.argv[1]))
native = json.load(open(sys.argv[2]))
backend, wasm_bytes = sys.argv[3], int(sys.argv[4])
if "error" in page or "error" in page.get("result", {}):
    sys.exit(f"{backend}: the page failed: {page.get('error') or page['result']['error']}")
summary = page["result"]["summary"]
ours, theirs = summary["rms_position_error_m"], native["rms_position_error_m"]
rel = abs(ours - theirs) / theirs
print(f"{backend} ({page['result']['adapter'] or 'unnamed adapter'}): RMS {ours:.6f} m, native CPU {theirs:.6f} m "
      f"({100 * rel:.4f} %); step {page['result']['step_ms_median']:.2f} ms (median, with the best "
      f"rollouts read back); page loaded in {page['load_ms']} ms, ready in {page['result']['ready_ms']:.0f} ms; "
      f"{len(page['console_errors'])} console errors; status lines {page['statuses']}")
problems = []
if not all(page["statuses"]) or not page["statuses"][-1].startswith("finished"):
    problems.append(f"the status lines read {page['statuses']} (an empty one, or no 'finished' at the end)")
if page["nonfinite"]:
    problems.append(f"the panel showed Infinity or NaN: {page['nonfinite'][0]!r}")
if page["console_errors"]:
    problems.append(f"console errors: {page['console_errors']}")
if rel > 0.05:
    problems.append(f"RMS {ours} m is {100 * rel:.2f} % from the native {theirs} m (over 5 %)")
if summary["diverged"] or summary["steps"] != native["steps"]:
    problems.append(f"flew {summary['steps']} steps (native {native['steps']}), diverged {summary['diverged']}")
if page["load_ms"] > 2000:
    problems.append(f"the page took {page['load_ms']} ms to load (over 2 s)")
if wasm_bytes > 3 * 1024 * 1024:
    problems.append(f"the wasm bundle is {wasm_bytes} bytes (over 3 MB)")
if problems:
    sys.exit(f"{backend}: " + "; ".join(problems))
PY
  python3 check_screenshot.py "$out/circle-$backend.png"
done

# Before the flight: the adapter held back, the page waits, and says so, over the path;
# then it flies by a clock that stands still.
url="http://127.0.0.1:$port/index.html?auto=1&preset=figure8&samples=500&seed=0&duration=2&pace=fast&backend=cpu"
node drive.mjs "$url" 600 "$out/figure8-cpu.png" --before-flight="$out/before-flight.png" \
  --frozen-clock >"$out/before-flight.json"
python3 - "$out/before-flight.json" <<'PY'
import json, sys
page = json.load(open(sys.argv[1]))
if "error" in page or "error" in page.get("result", {}):
    sys.exit(f"before the flight: the page failed: {page.get('error') or page['result']['error']}")
print(f"before the flight: status {page['preflight_status']!r}; then {page['statuses']}; "
      f"by a clock that stands still, step {page['panel']['step']!r} and rate {page['panel']['rate']!r}")
problems = []
if "adapter" not in (page["preflight_status"] or ""):
    problems.append(f"waiting for the adapter, the status read {page['preflight_status']!r}")
if not all(page["statuses"]) or not page["statuses"][-1].startswith("finished"):
    problems.append(f"the status lines read {page['statuses']}")
if page["nonfinite"] or page["console_errors"]:
    problems.append(f"Infinity or NaN shown: {page['nonfinite'][:1]}; console errors: {page['console_errors']}")
if page["panel"] != {"step": "—", "rate": "—"}:
    problems.append(f"with no time measured, the panel read {page['panel']}")
if problems:
    sys.exit("before the flight: " + "; ".join(problems))
PY
python3 check_screenshot.py "$out/before-flight.png" --before-flight

# One shot, as `chromium --headless --virtual-time-budget` takes a page: virtual time does
# not pass while a step runs, so every step measures 0 ms. How far the page gets in the
# budget varies (the wasm compiles in real time), so each stage must read right: a status
# always, and no 0.00 ms, Infinity or NaN once it flies. On WebGPU, with the GPU disabled,
# the page must say why it does not fly; its screenshot is kept to look at.
oneshot() {
  timeout 300 chromium --headless --no-sandbox --disable-gpu --disable-background-networking \
    --disable-component-update --disable-sync --no-first-run --virtual-time-budget=5000 \
    --window-size=1200,900 "$@" 2>/dev/null
}
page="http://127.0.0.1:$port/index.html?auto=1&samples=500&seed=0&duration=10&pace=fast"
oneshot --dump-dom "$page&preset=circle&backend=cpu" >"$out/oneshot-cpu.html"
oneshot --dump-dom "$page&preset=figure8&backend=webgpu" >"$out/oneshot-webgpu.html"
oneshot --screenshot="$out/oneshot-webgpu.png" "$page&preset=figure8&backend=webgpu" >/dev/null
python3 - "$out/oneshot-cpu.html" "$out/oneshot-webgpu.html" <<'PY'
import html, re, sys
def text(dom, id):
    m = re.search(rf'id="{id}"[^>]*>(.*?)</(?:div|td)>', dom, re.S)
    return html.unescape(re.sub(r"<[^>]+>", "", m.group(1))).strip() if m else None
problems = []
for path, backend in zip(sys.argv[1:], ["cpu", "webgpu"]):
    dom = open(path).read()
    aside = re.search(r"<aside>(.*?)</aside>", dom, re.S)
    panel = {id: text(dom, id) for id in ["status", "s-time", "s-step", "s-rate"]}
    print(f"one shot, {backend}: {panel}")
    if not panel["status"]:
        problems.append(f"{backend}: no status")
    if not aside or re.search(r"Infinity|NaN", aside.group(1)):
        problems.append(f"{backend}: Infinity or NaN in the panel (or no panel)")
    if panel["s-step"] in ("0.00 ms", None):
        problems.append(f"{backend}: the step time reads {panel['s-step']!r}")
if problems:
    sys.exit("one shot: " + "; ".join(problems))
PY

# The page's benchmark and the native `quadmppi bench` of the same steps, one after the
# other, so the two are compared in one run (as ratios; timings drift between runs).
ks="${QUADMPPI_WEB_BENCH_KS:-500,4096}"
node drive.mjs "http://127.0.0.1:$port/index.html?bench=1&backends=webgpu,cpu&ks=$ks" 600 \
  "$out/bench.png" >"$out/bench.json"
"$bin" bench --backend all --trajectory precise-circle --samples "$ks" --iters 40 --json \
  --quiet >"$out/bench-native.json"
python3 - "$out/bench.json" "$out/bench-native.json" <<'PY'
import json, sys
page = json.load(open(sys.argv[1]))
native = json.load(open(sys.argv[2]))
if "error" in page:
    sys.exit(f"bench: the page failed: {page['error']}")
if page["console_errors"]:
    sys.exit(f"bench: console errors: {page['console_errors']}")
if page["nonfinite"] or page["statuses"][-1] != "benchmark done":
    sys.exit(f"bench: status lines {page['statuses']}; Infinity or NaN shown: {page['nonfinite'][:1]}")
twin = {"webgpu": ("gpu", "wgsl"), "cpu": ("cpu", "lanes")}
print("benchmark, the precise circle's full controller step (median ms; M sample-steps/s):")
for row in page["result"]["bench"]:
    if "error" in row:
        sys.exit(f"bench: {row}")
    backend, path = twin[row["backend"]]
    n = next((r for r in native if r["backend"] == backend and r["path"] == path
              and r["samples"] == row["samples"]), None)
    line = (f"  page {row['backend']:6} on {row['adapter']:<33} K = {row['samples']:6}: "
            f"{row['ms_per_step_median']:8.2f} ms, {row['sample_steps_per_s'] / 1e6:7.2f} M/s")
    if n:
        line += (f" | native {backend} on {n['adapter']}: {n['ms_per_iter_median']:8.2f} ms "
                 f"(page/native {row['ms_per_step_median'] / n['ms_per_iter_median']:.1f}×)")
    print(line)
PY
# A benchmark flies nothing: the canvas keeps the path drawn before a flight.
python3 check_screenshot.py "$out/bench.png" --before-flight
echo "web/test.sh passed"
