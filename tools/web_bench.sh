#!/usr/bin/env bash
# Web runtime benchmark: the wasm decoder in Node and in Chromium (on the page's thread and in
# its Web Worker) against the native decoder, on dance and the bundled samples: open time (basis
# and factorization), decode time per frame, and through the demo page with the worker decoder
# the time from "bytes available" to the first animated frame on screen and the longest
# main-thread task (Long Tasks API) from then to 2 s of playback.
#
#   tools/web_bench.sh [ROUNDS] [MATCH]   # default 3 rounds, runtimes interleaved in each round;
#                                         # MATCH: only the files whose name contains it
#
# Converts into target/web-bench/ when missing: dance at the defaults (l = 200) with the derived
# and the embedded basis, dance with few bases under a trajectory layer (rate control's choice
# for --max-sted 0.02, displacement fit: l = 13, 14 components), and the samples. Dance is
# skipped with a message when ../shared/data is absent. Prints one JSON line per measurement
# and a summary (median over rounds; wasm per-frame = its warm passes, see web/sac-bench.js).
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${1:-3}
MATCH=${2:-}
SEQ=../shared/data/sequences/dance
D=target/web-bench
mkdir -p "$D"
cargo build --release --bin gltf-sac -p gltf-sac
cargo build --release -p sac-decoder --example play_clip
[ -f web/sac_decoder.wasm ] || web/build-wasm.sh
C=target/release/gltf-sac
FILES=()
if [ -f "$SEQ/dance.pc2" ]; then
  for mode in derived embedded; do
    [ -f "$D/dance-$mode.glb" ] || $C --mesh "$SEQ/dance.ref.obj" "$SEQ/dance.pc2" "$D/dance-$mode.glb" --basis "$mode"
    FILES+=("$D/dance-$mode.glb")
  done
  [ -f "$D/dance-l13.glb" ] || $C --mesh "$SEQ/dance.ref.obj" "$SEQ/dance.pc2" "$D/dance-l13.glb" \
    --bases 13 --step 3.54e-3 --side-coarseness 1 --refresh 10 --max-error 0 \
    --trajectory-components 14 --trajectory-step 7.04e-4
  FILES+=("$D/dance-l13.glb")
else
  echo "SKIPPED dance: $SEQ not found (third-party data, not in the repository)"
fi
[ -f "$D/twist.glb" ] || $C --mesh samples/twist.obj samples/twist.pc2 "$D/twist.glb"
for s in skinned_tube morph_wave; do [ -f "$D/$s.glb" ] || $C "samples/$s.glb" "$D/$s.glb"; done
FILES+=("$D/twist.glb" "$D/skinned_tube.glb" "$D/morph_wave.glb")
: > "$D/results.jsonl"
for r in $(seq "$ROUNDS"); do
  for f in "${FILES[@]}"; do
    [[ "$f" == *"$MATCH"* ]] || continue
    target/release/examples/play_clip "$f" --json "$D/native.json" > /dev/null
    node -e 'const r=JSON.parse(require("fs").readFileSync(process.argv[1]));r.runtime="native";console.log(JSON.stringify(r))' "$D/native.json" | tee -a "$D/results.jsonl"
    node tools/wasm_bench.mjs "$f" | tee -a "$D/results.jsonl"
    { node tools/browser_test.mjs --bench "$f" 2>/dev/null || true; } | grep '^{' | tee -a "$D/results.jsonl"
    { node tools/browser_test.mjs --first-frame "$f" --warm 0 2>/dev/null || true; } | grep '^{' | sed 's/"runtime":"chromium-worker"/"runtime":"chromium-page"/' | tee -a "$D/results.jsonl"
    { node tools/browser_test.mjs --first-frame "$f" 2>/dev/null || true; } | grep '^{' | sed 's/"runtime":"chromium-worker"/"runtime":"chromium-warm"/' | tee -a "$D/results.jsonl"
  done
done
node - "$D/results.jsonl" <<'JS'
const rows = require('fs').readFileSync(process.argv[2], 'utf8').trim().split('\n').map(JSON.parse);
const med = (a) => { const s = a.filter((x) => x != null).sort((x, y) => x - y); return s.length ? s[Math.floor((s.length - 1) / 2)] : null; };
const kind = (r) => (r.runtime.startsWith('node') ? 'node' : r.runtime);
const name = (r) => r.file.replace(/^.*\//, '').replace(/\.glb$/, '');
const g = {};
for (const r of rows) (g[`${name(r)} ${kind(r)}`] ??= []).push(r);
const ms = (r) => (Array.isArray(r.msPerFrame) ? Math.min(...r.msPerFrame.slice(1)) : r.msPerFrame);
const f = (x, d) => (x == null ? '—' : x.toFixed(d));
const get = (file, rt, fn) => med((g[`${file} ${rt}`] ?? []).map(fn));
console.log('| file | open s: native / Node / Chromium page / worker | first frame ms, cold / warmed | longest task ms (plugin) | ms/frame: native / Node / worker (× native) |');
console.log('|---|---|---|---|---|');
for (const file of [...new Set(rows.map(name))]) {
  const o = (rt) => get(file, rt, (r) => r.openSeconds);
  const nat = get(file, 'native', ms), nd = get(file, 'node', ms), wk = get(file, 'chromium-worker', ms);
  const ff = (rt) => get(file, rt, (r) => r.firstFrameMs);
  console.log(`| ${file} | ${f(o('native'), 3)} / ${f(o('node'), 3)} / ${f(o('chromium'), 3)} / ${f(o('chromium-worker'), 3)} | ` +
    `${f(ff('chromium-page'), 0)} / ${f(ff('chromium-warm'), 0)} | ${f(get(file, 'chromium-page', (r) => r.longestTaskMs), 0)} (${f(get(file, 'chromium-page', (r) => r.pluginLongestMs), 0)}) | ` +
    `${f(nat, 2)} / ${f(nd, 2)} / ${f(wk, 2)} (${f(nd / nat, 1)}, ${f(wk / nat, 1)}) |`);
}
JS
