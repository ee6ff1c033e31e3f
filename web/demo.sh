#!/usr/bin/env bash
# One command for the demo (`npm run demo`): build the wasm decoder, convert the bundled twist
# sample into web/demo/twist.glb, and serve the repository root at http://127.0.0.1:8080/web/.
set -euo pipefail
cd "$(dirname "$0")/.."
web/build-wasm.sh
mkdir -p web/demo
if [ ! -f web/demo/twist.glb ] || [ samples/twist.pc2 -nt web/demo/twist.glb ]; then
  cargo run --release --bin gltf-sac -- --mesh samples/twist.obj samples/twist.pc2 web/demo/twist.glb
fi
exec node tools/serve.mjs "${PORT:-8080}"
