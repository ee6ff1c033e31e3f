// Node test of web/sac_decoder.wasm through web/sac-decoder.js against the native decoder.
//
//   node tools/wasm_node_test.mjs FILE.glb NATIVE.f32 [FILE2.glb NATIVE2.f32 ...]
//
// NATIVE.f32 comes from `cargo run -p sac-decoder --example play_clip -- FILE.glb --dump
// NATIVE.f32` (all positions, then all normals, of clip 0). Every frame's positions must agree
// within 1e-5 of the bounding-box diagonal of frame 0, normals within 1e-4 (unit vectors);
// random access, the .gltf-style open and hostile input are checked too.
import { readFile } from 'node:fs/promises';
import { MeshoptDecoder } from 'three/examples/jsm/libs/meshopt_decoder.module.js';
import { loadDecoder, SacError } from '../web/sac-decoder.js';
import { diagonal, maxAbsDiff } from './frame_compare.mjs';

const args = process.argv.slice(2);
if (args.length < 2 || args.length % 2) {
  console.error('usage: wasm_node_test.mjs FILE.glb NATIVE.f32 ...');
  process.exit(2);
}
const sac = await loadDecoder(undefined, { meshopt: MeshoptDecoder });
let failures = 0;
const fail = (msg) => {
  console.error(`FAIL ${msg}`);
  failures++;
};

for (let a = 0; a < args.length; a += 2) {
  const glb = new Uint8Array(await readFile(args[a]));
  const native = new Float32Array((await readFile(args[a + 1])).buffer.slice(0));
  const asset = sac.openGLB(glb);
  const clip = asset.clips[0];
  const n = 3 * clip.vertexCount;
  const F = clip.frameCount;
  if (native.length !== 2 * F * n) {
    fail(`${args[a]}: native dump has ${native.length} floats, expected ${2 * F * n}`);
    continue;
  }
  const diag = diagonal(native.subarray(0, n));
  let worstP = 0;
  let worstN = 0;
  const t0 = performance.now();
  asset.openClip(0);
  const openMs = performance.now() - t0;
  let f = 0;
  for (let r; (r = asset.next(0, { normals: true })); f++) {
    if (r.index !== f) fail(`${args[a]}: next() gave frame ${r.index}, expected ${f}`);
    worstP = Math.max(worstP, maxAbsDiff(r.positions, native.subarray(f * n, (f + 1) * n)));
    worstN = Math.max(worstN, maxAbsDiff(r.normals, native.subarray((F + f) * n, (F + f + 1) * n)));
  }
  if (f !== F) fail(`${args[a]}: ${f} frames decoded, the clip has ${F}`);
  const relP = worstP / diag;
  console.log(
    `${args[a]}: ${F} frames × ${clip.vertexCount} vertices (${clip.basis} basis, open ${openMs.toFixed(1)} ms): ` +
      `max position error ${relP.toExponential(2)} × diagonal, max normal error ${worstN.toExponential(2)}`,
  );
  if (!(relP <= 1e-5)) fail(`${args[a]}: positions differ by ${relP} of the diagonal (> 1e-5)`);
  if (!(worstN <= 1e-4)) fail(`${args[a]}: normals differ by ${worstN} (> 1e-4)`);

  // Random access (backwards, then a frame past a refresh point) gives the same frames.
  for (const k of [F - 1, Math.floor(F / 2), 1, 0, F - 1]) {
    const { positions } = asset.frame(0, k);
    const d = maxAbsDiff(positions, native.subarray(k * n, (k + 1) * n)) / diag;
    if (!(d <= 1e-5)) fail(`${args[a]}: frame(${k}) differs by ${d} of the diagonal`);
  }
  try {
    asset.frame(0, F);
    fail(`${args[a]}: frame(${F}) past the end did not throw`);
  } catch (e) {
    if (!(e instanceof SacError) || !/frame index/.test(e.message)) fail(`${args[a]}: past the end: ${e}`);
  }
  asset.close();

  // The same file opened as glTF JSON + buffers (what the three.js plugin does).
  const dv = new DataView(glb.buffer, glb.byteOffset);
  const jsonLen = dv.getUint32(12, true);
  const json = new TextDecoder().decode(glb.subarray(20, 20 + jsonLen));
  const binLen = dv.getUint32(20 + jsonLen, true);
  const bin = glb.subarray(28 + jsonLen, 28 + jsonLen + binLen);
  const a2 = sac.openGLTF(json, [bin]);
  const last = a2.frame(0, F - 1).positions;
  const d2 = maxAbsDiff(last, native.subarray((F - 1) * n, F * n)) / diag;
  if (!(d2 <= 1e-5)) fail(`${args[a]}: openGLTF last frame differs by ${d2}`);
  a2.close();

  // Flipped bytes inside the BIN chunk (stream, mesh, maps): each open + full decode either
  // works (finite output) or throws a SacError; a Rust panic would surface as a wasm trap
  // (RuntimeError) and fail here.
  const tries = clip.basis === 'embedded' ? 24 : 6;
  let rejected = 0;
  for (let t = 0; t < tries; t++) {
    const bad = glb.slice();
    const off = 28 + jsonLen + Math.floor(((t + 0.5) / tries) * binLen);
    bad[off] ^= 0xa5;
    try {
      const b = sac.openGLB(bad);
      try {
        for (let r; (r = b.next(0)); ) {
          if (!r.positions.every(Number.isFinite)) fail(`${args[a]}: byte ${off} flipped gives non-finite positions`);
        }
      } finally {
        b.close();
      }
    } catch (e) {
      if (!(e instanceof SacError)) fail(`${args[a]}: byte ${off} flipped: ${e} (not a SacError)`);
      rejected++;
    }
  }
  console.log(`  ${tries} flipped bytes: ${rejected} rejected with a SacError, the rest decode to finite frames`);

  // Hostile input: a truncated file and garbage give clean errors.
  for (const [what, bytes] of [
    ['truncated', glb.subarray(0, glb.length - 100)],
    ['garbage', new Uint8Array(64).fill(7)],
  ]) {
    try {
      const bad = sac.openGLB(bytes);
      bad.frame(0, F - 1);
      bad.close();
      fail(`${args[a]}: ${what} input decoded without an error`);
    } catch (e) {
      if (!(e instanceof SacError)) fail(`${args[a]}: ${what} input threw ${e} (not a SacError)`);
      else console.log(`  ${what} input: ${e.message}`);
    }
  }
}
if (failures) {
  console.error(`${failures} failure(s)`);
  process.exit(1);
}
console.log('wasm decoder agrees with the native decoder');
