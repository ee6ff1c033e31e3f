// Where the wasm decoder spends opening a clip and decoding its frames, in Node: V8's sampling
// profiler around `openClip` and around one pass over the frames, self time per function.
// Function names need a module with its name section (the release module is stripped):
//
//   RUSTFLAGS="-C target-feature=+simd128" cargo rustc -p sac-decoder --lib --crate-type cdylib \
//     --target wasm32-unknown-unknown --profile wasmprof --config 'profile.wasmprof.inherits="release"' \
//     --config 'profile.wasmprof.lto=true' --config 'profile.wasmprof.codegen-units=1' \
//     --config 'profile.wasmprof.strip=false' --config 'profile.wasmprof.panic="abort"'
//   node tools/wasm_profile.mjs FILE.glb target/wasm32-unknown-unknown/wasmprof/sac_decoder.wasm [--top N]
//
// Without MODULE.wasm it profiles web/sac_decoder.wasm (functions then show as indices).
import { readFile } from 'node:fs/promises';
import { Session } from 'node:inspector/promises';
import { MeshoptDecoder } from 'three/examples/jsm/libs/meshopt_decoder.module.js';
import { loadDecoder } from '../web/sac-decoder.js';

const args = process.argv.slice(2);
const topIdx = args.indexOf('--top');
const top = topIdx >= 0 ? Number(args.splice(topIdx, 2)[1]) : 25;
const [file, wasm] = args;
if (!file) {
  console.error('usage: wasm_profile.mjs FILE.glb [MODULE.wasm] [--top N]');
  process.exit(2);
}
const sac = await loadDecoder(wasm ? await readFile(wasm) : undefined, { meshopt: MeshoptDecoder });
const asset = sac.openGLB(new Uint8Array(await readFile(file)));
const inspector = new Session();
inspector.connect();
await inspector.post('Profiler.enable');
await inspector.post('Profiler.setSamplingInterval', { interval: 200 });

async function profile(label, fn) {
  await inspector.post('Profiler.start');
  const t = performance.now();
  fn();
  const ms = performance.now() - t;
  const { profile: p } = await inspector.post('Profiler.stop');
  const self = new Map();
  const dt = new Map();
  for (let i = 0; i < p.samples.length; i++) {
    dt.set(p.samples[i], (dt.get(p.samples[i]) ?? 0) + (p.timeDeltas[i] ?? 0));
  }
  let total = 0;
  for (const node of p.nodes) {
    const us = dt.get(node.id) ?? 0;
    const name = node.callFrame.functionName || `(${node.callFrame.url || 'anonymous'})`;
    self.set(name, (self.get(name) ?? 0) + us);
    total += us;
  }
  console.log(`${label}: ${ms.toFixed(0)} ms wall; self time by function:`);
  for (const [name, us] of [...self].sort((a, b) => b[1] - a[1]).slice(0, top)) {
    console.log(`  ${(us / 1e3).toFixed(1).padStart(8)} ms ${((100 * us) / total).toFixed(1).padStart(5)} %  ${name.slice(0, 110)}`);
  }
}

await profile('open clip 0', () => asset.openClip(0));
const positions = new Float32Array(3 * asset.clips[0].vertexCount);
await profile('decode clip 0', () => {
  asset.frame(0, 0, { positions });
  while (asset.next(0, { positions }));
});
asset.close();
inspector.disconnect();
