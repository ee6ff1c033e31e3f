#!/usr/bin/env bash
# Build web/sac_decoder.wasm: the sac-decoder crate for wasm32-unknown-unknown as a cdylib with
# its C-ABI exports (decoder/src/ffi.rs). Native builds are untouched: the crate type and the
# size-tuned profile are given here, not in Cargo.toml. serde_json only parses the glTF JSON once
# per file, so it is built for size ("z": 6 KB smaller); the per-frame code stays at opt-level 3.
#   web/build-wasm.sh            # release build, copies to web/sac_decoder.wasm
#   SAC_WASM_FEATURES=wasm-gemm-simd web/build-wasm.sh   # gemm's SIMD128 kernels (faster open, +12 KB)
set -euo pipefail
cd "$(dirname "$0")/.."
rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown \
  || rustup target add wasm32-unknown-unknown
# simd128: pulp/faer pick their wasm SIMD paths at compile time (no runtime dispatch on wasm);
# every current browser and Node ≥ 16 runs it.
RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+simd128" \
cargo rustc -p sac-decoder --lib --crate-type cdylib --target wasm32-unknown-unknown \
  ${SAC_WASM_FEATURES:+--features "$SAC_WASM_FEATURES"} \
  --profile wasm \
  --config 'profile.wasm.inherits="release"' \
  --config "profile.wasm.opt-level=${SAC_WASM_OPT:-3}" \
  --config 'profile.wasm.lto=true' \
  --config 'profile.wasm.codegen-units=1' \
  --config 'profile.wasm.debug=0' \
  --config 'profile.wasm.strip=true' \
  --config 'profile.wasm.panic="abort"' \
  --config 'profile.wasm.package.serde_json.opt-level="z"'
RAW="${CARGO_TARGET_DIR:-target}/wasm32-unknown-unknown/wasm/sac_decoder.wasm"
# Binaryen's optimizer (npm `binaryen`, a devDependency) takes another ~10 % off; without it the
# raw module works the same, only larger. -Os, not -O3: 3.1 KB smaller at the same decode speed
# (dance in Node; rustc's own opt-level "s" would be 3.4× slower).
WASM_OPT=node_modules/.bin/wasm-opt
if [ -x "$WASM_OPT" ]; then
  "$WASM_OPT" -Os --enable-simd --enable-bulk-memory --enable-nontrapping-float-to-int \
    --enable-sign-ext --enable-mutable-globals "$RAW" -o web/sac_decoder.wasm
else
  echo "note: $WASM_OPT missing (npm ci installs it); copying the unoptimized module" >&2
  cp "$RAW" web/sac_decoder.wasm
fi
ls -l web/sac_decoder.wasm
