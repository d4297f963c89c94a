#!/usr/bin/env bash
# The page in a real browser: builds it (web/build.sh), serves web/ on 127.0.0.1, and drives
# Debian's headless Chromium (playwright-core) through three runs:
#   - the circle, 10 s, K = 500, seed 0, on WebGPU (SwiftShader where there is no GPU) and
#     on the wasm CPU backend: each RMS within 5 % of the native CPU backend's flight of
#     the same scenario (`quadmppi fly`), no console error, the page loaded in under 2 s,
#     and a screenshot with the path, the track and the rollouts drawn (check_screenshot.py);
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
      f"{len(page['console_errors'])} console errors")
problems = []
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
echo "web/test.sh passed"
