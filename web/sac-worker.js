// Module worker that owns a sac_decoder.wasm instance: opening assets (the basis and the solver
// factorization, the slow step) and decoding frames run here, off the page's main thread.
// The page talks to it through `loadWorkerDecoder()` in sac-decoder.js; this file only routes
// messages to the synchronous API of the same module.
//
// Request:  { id, op, ...args }     Reply: { id, ok: true, value } or { id, ok: false, error }
// ops: init { wasm, meshopt? (URL of a module exporting MeshoptDecoder) }, openGLB { bytes }, openGLTF { json, buffers }, openClip { asset, clip },
//      frame { asset, clip, frame, normals }, next { asset, clip, normals }, close { asset },
//      warmUp { url? }, bench { bytes, passes }.
// Frame replies transfer their Float32Arrays (no copy) and carry the worker-side decode time.
import { loadDecoder } from './sac-decoder.js';
import { benchDecode } from './sac-bench.js';

let decoder = null;
const assets = new Map(); // id -> SacAsset
let nextAsset = 1;

function asset(id) {
  const a = assets.get(id);
  if (!a) throw new Error(`no open asset ${id}`);
  return a;
}

function register(a) {
  const id = nextAsset++;
  assets.set(id, a);
  return { asset: id, clips: a.clips };
}

const ops = {
  async init({ wasm, meshopt }) {
    const options = meshopt ? { meshopt: (await import(meshopt)).MeshoptDecoder } : {};
    decoder ??= await loadDecoder(wasm, options);
    return true;
  },
  openGLB({ bytes }) {
    return register(decoder.openGLB(bytes));
  },
  openGLTF({ json, buffers }) {
    return register(decoder.openGLTF(json, buffers));
  },
  openClip({ asset: id, clip }) {
    const t = performance.now();
    asset(id).openClip(clip);
    return { ms: performance.now() - t };
  },
  frame({ asset: id, clip, frame, normals }) {
    const t = performance.now();
    const r = asset(id).frame(clip, frame, { normals });
    return { index: frame, ...r, ms: performance.now() - t };
  },
  next({ asset: id, clip, normals }) {
    const t = performance.now();
    const r = asset(id).next(clip, { normals });
    return r && { ...r, ms: performance.now() - t };
  },
  close({ asset: id }) {
    assets.get(id)?.close();
    assets.delete(id);
    return true;
  },
  async warmUp({ url }) {
    // The module's own warm-up, or: open a small asset and decode its frames, so the engine's
    // optimizing tier has compiled the solver and the reconstruction before the real file.
    if (!url) return { ms: decoder.warmUp() };
    const t = performance.now();
    const res = await fetch(url);
    if (!res.ok) throw new Error(`cannot fetch ${url}: HTTP ${res.status}`);
    const a = decoder.openGLB(new Uint8Array(await res.arrayBuffer()));
    try {
      for (let c = 0; c < a.clips.length; c++) while (a.next(c));
    } finally {
      a.close();
    }
    return { ms: performance.now() - t };
  },
  bench({ bytes, passes }) {
    return benchDecode(decoder, bytes, passes);
  },
};

self.onmessage = async (ev) => {
  const { id, op, ...args } = ev.data;
  try {
    const fn = ops[op];
    if (!fn) throw new Error(`unknown request ${op}`);
    if (op !== 'init' && !decoder) throw new Error('decoder not initialised');
    const value = await fn(args);
    const transfer = [];
    if (value?.positions) transfer.push(value.positions.buffer);
    if (value?.normals) transfer.push(value.normals.buffer);
    self.postMessage({ id, ok: true, value }, transfer);
  } catch (e) {
    self.postMessage({ id, ok: false, error: String(e?.message ?? e), name: e?.name });
  }
};
