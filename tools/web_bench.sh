#!/usr/bin/env bash
# Web runtime benchmark: decode time per frame of the wasm decoder in Node and in Chromium
# against the native decoder, and the basis cost at load (derived and embedded), on dance.
#
#   tools/web_bench.sh [ROUNDS]      # default 3 rounds, runtimes interleaved in each round
#
# Converts dance with the CLI at its defaults (l = 200) into target/web-bench/ when missing;
# skips with a message when ../shared/data is absent. Prints one JSON line per measurement and
# a summary (median over rounds; wasm per-frame = its warm passes, see web/sac-bench.js).
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${1:-3}
SEQ=../shared/data/sequences/dance
if [ ! -f "$SEQ/dance.pc2" ]; then
  echo "skipped: $SEQ not found (third-party data, not in the repository)"
  exit 0
fi
D=target/web-bench
mkdir -p "$D"
cargo build --release --bin gltf-sac -p gltf-sac
cargo build --release -p sac-decoder --example play_clip
[ -f web/sac_decoder.wasm ] || web/build-wasm.sh
for mode in derived embedded; do
  [ -f "$D/dance-$mode.glb" ] || target/release/gltf-sac --mesh "$SEQ/dance.ref.obj" \
    "$SEQ/dance.pc2" "$D/dance-$mode.glb" --basis "$mode"
done
: > "$D/results.jsonl"
for r in $(seq "$ROUNDS"); do
  for mode in derived embedded; do
    f="$D/dance-$mode.glb"
    target/release/examples/play_clip "$f" --json "$D/native.json" > /dev/null
    node -e 'const r=JSON.parse(require("fs").readFileSync(process.argv[1]));r.runtime="native";console.log(JSON.stringify(r))' "$D/native.json" | tee -a "$D/results.jsonl"
    node tools/wasm_bench.mjs "$f" | tee -a "$D/results.jsonl"
    node tools/browser_test.mjs --bench "$f" | tee -a "$D/results.jsonl"
  done
done
node - "$D/results.jsonl" <<'JS'
const rows = require('fs').readFileSync(process.argv[2], 'utf8').trim().split('\n').map(JSON.parse);
const med = (a) => { const s = [...a].sort((x, y) => x - y); return s[Math.floor((s.length - 1) / 2)]; };
const kind = (r) => (r.runtime === 'native' ? 'native' : r.runtime === 'chromium' ? 'chromium' : 'node');
const groups = {};
for (const r of rows) {
  const k = `${r.basis} ${kind(r)}`;
  (groups[k] ??= []).push(r);
}
const ms = (r) => (Array.isArray(r.msPerFrame) ? Math.min(...r.msPerFrame.slice(1)) : r.msPerFrame);
const first = (r) => (Array.isArray(r.msPerFrame) ? r.msPerFrame[0] : r.msPerFrame);
console.log('| basis | runtime | open s | ms/frame | ms/frame, first pass | × native |');
console.log('|---|---|---|---|---|---|');
for (const basis of ['derived', 'embedded']) {
  const nat = med((groups[`${basis} native`] ?? []).map(ms));
  for (const rt of ['native', 'node', 'chromium']) {
    const g = groups[`${basis} ${rt}`] ?? [];
    if (!g.length) continue;
    const m = med(g.map(ms));
    console.log(`| ${basis} | ${rt} | ${med(g.map((r) => r.openSeconds)).toFixed(3)} | ${m.toFixed(2)} | ${med(g.map(first)).toFixed(2)} | ${(m / nat).toFixed(2)} |`);
  }
}
JS
