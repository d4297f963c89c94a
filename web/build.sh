#!/usr/bin/env bash
# Builds the page's wasm module into web/pkg/ (quadmppi_web.js and quadmppi_web_bg.wasm).
# Needs the wasm32 target and wasm-bindgen-cli of exactly the wasm-bindgen version in
# Cargo.toml: rustup target add wasm32-unknown-unknown;
# cargo install wasm-bindgen-cli --version 0.2.130
set -euo pipefail
cd "$(dirname "$0")"
want=$(sed -n 's/^wasm-bindgen = "=\(.*\)"/\1/p' Cargo.toml)
have=$(wasm-bindgen --version 2>/dev/null | awk '{print $2}' || true)
if [ "$have" != "$want" ]; then
  echo "web/build.sh: wasm-bindgen-cli $want is needed (found: ${have:-none});" \
    "cargo install wasm-bindgen-cli --version $want" >&2
  exit 1
fi
cargo build --release --target wasm32-unknown-unknown
# Wherever cargo builds (CARGO_TARGET_DIR may move it).
target=$(cargo metadata --format-version 1 --no-deps |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
rm -rf pkg.partial
wasm-bindgen --target web --no-typescript --out-dir pkg.partial \
  "$target/wasm32-unknown-unknown/release/quadmppi_web.wasm"
rm -rf pkg
mv pkg.partial pkg
ls -l pkg
