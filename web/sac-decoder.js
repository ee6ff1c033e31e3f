// ES module around sac_decoder.wasm (the Rust sac-decoder crate built for
// wasm32-unknown-unknown; C-ABI exports in decoder/src/ffi.rs). No decoding happens in
// JavaScript: this file only moves bytes in and Float32Arrays out.
//
//   import { loadDecoder } from './sac-decoder.js';
//   const sac = await loadDecoder();                 // fetches ./sac_decoder.wasm
//   const asset = sac.openGLB(new Uint8Array(glbBytes));
//   asset.clips;                                      // [{name, mesh, primitive, node, frameCount,
//                                                     //   frameRate, vertexCount, basis, duration}]
//   const { positions, normals } = asset.frame(0, 10, { normals: true });
//   asset.close();
//
// In a browser, `loadWorkerDecoder()` (below) runs the same decoder in a Web Worker with the
// same calls returning promises, so opening a clip never blocks the page.
//
// Positions are x0 y0 z0 x1 … in the glTF primitive's vertex order and local units; frame i
// is shown at i / frameRate seconds; frame 0 is the base mesh.
//
// EXT_meshopt_compression (gltf-sac's default output codes the base POSITION, indices and
// vertexMap the decoder reads): the module has no meshopt codec of its own, the host has one.
// `loadDecoder(source, { meshopt: MeshoptDecoder })` (three.js's or npm meshoptimizer's) makes
// openGLB / openGLTF decode those views first; the three.js plugin hands over views GLTFLoader
// has decoded already ({@link withDecodedViews}).

const SAC_END = -1;
const MESHOPT = 'EXT_meshopt_compression';

/**
 * The bufferViews the SAC decoder reads that are coded with EXT_meshopt_compression: each
 * stream's vertexMap and its primitive's POSITION and indices.
 */
export function codedDecoderViews(json) {
  const streams = json.extensions?.EXT_spectral_animation?.streams ?? [];
  const views = new Set();
  const add = (accessor) => {
    const v = json.accessors?.[accessor]?.bufferView;
    if (v != null && json.bufferViews?.[v]?.extensions?.[MESHOPT]) views.add(v);
  };
  for (const s of streams) {
    if (s.vertexMap != null) add(s.vertexMap);
    const prim = json.meshes?.[s.mesh]?.primitives?.[s.primitive];
    if (prim) {
      add(prim.attributes?.POSITION);
      if (prim.indices != null) add(prim.indices);
    }
  }
  return [...views];
}

/**
 * `json` (an object, not changed) and `buffers` with the views `decoded` holds (a Map from
 * bufferView index to its decoded bytes) as plain views of one more buffer: what the decoder
 * reads without a meshopt codec. Returns { json, buffers }.
 */
export function withDecodedViews(json, buffers, decoded) {
  if (!decoded.size) return { json, buffers };
  const out = { ...json, buffers: [...(json.buffers ?? [])], bufferViews: [...json.bufferViews] };
  // The decoded views go in a buffer after the declared ones: fallback buffers, which hold
  // no data, may be missing from `buffers`.
  const given = [...buffers];
  for (let i = given.length; i < out.buffers.length; i++) {
    if (!out.buffers[i]?.extensions?.[MESHOPT]?.fallback) {
      throw new SacError(`buffers given: ${buffers.length}, the document declares ${out.buffers.length}`);
    }
    given.push(new Uint8Array(0));
  }
  const parts = [];
  let length = 0;
  for (const [v, bytes] of decoded) {
    const u8 = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
    const { extensions, ...view } = json.bufferViews[v];
    const rest = { ...extensions };
    delete rest[MESHOPT];
    length = Math.ceil(length / 4) * 4;
    out.bufferViews[v] = { ...view, buffer: out.buffers.length, byteOffset: length, byteLength: u8.byteLength };
    if (Object.keys(rest).length) out.bufferViews[v].extensions = rest;
    parts.push([length, u8]);
    length += u8.byteLength;
  }
  const joined = new Uint8Array(length);
  for (const [offset, u8] of parts) joined.set(u8, offset);
  out.buffers.push({ byteLength: length });
  return { json: out, buffers: [...given, joined] };
}

/** The bytes of coded view `v` through `meshopt` (a MeshoptDecoder whose `ready` resolved). */
function decodeMeshoptView(json, buffers, v, meshopt) {
  const view = json.bufferViews[v];
  const ext = view.extensions[MESHOPT];
  const src = buffers[ext.buffer ?? 0];
  const u8 = src instanceof Uint8Array ? src : new Uint8Array(src);
  const offset = ext.byteOffset ?? 0;
  if (!(offset + ext.byteLength <= u8.byteLength) || !(ext.count * ext.byteStride <= view.byteLength)) {
    throw new SacError(`bufferView ${v}: ${MESHOPT} data past its buffer or its byteLength`);
  }
  const out = new Uint8Array(view.byteLength);
  try {
    meshopt.decodeGltfBuffer(out, ext.count, ext.byteStride, u8.subarray(offset, offset + ext.byteLength),
      ext.mode, ext.filter ?? 'NONE');
  } catch (e) {
    throw new SacError(`bufferView ${v}: ${MESHOPT}: ${e.message ?? e}`);
  }
  return out;
}

/** Parse a GLB container: { json (object), bin (Uint8Array or undefined) }. */
function parseGLB(bytes) {
  const u8 = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
  const dv = new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
  if (u8.byteLength < 20 || dv.getUint32(0, true) !== 0x46546c67) throw new SacError('not a GLB file');
  const jsonLen = dv.getUint32(12, true);
  if (20 + jsonLen > u8.byteLength) throw new SacError('GLB JSON chunk past the end of the file');
  let json;
  try {
    json = JSON.parse(new TextDecoder().decode(u8.subarray(20, 20 + jsonLen)));
  } catch (e) {
    throw new SacError(`GLB JSON chunk: ${e.message}`);
  }
  let bin;
  const at = 20 + jsonLen;
  if (at + 8 <= u8.byteLength && dv.getUint32(at + 4, true) === 0x004e4942) {
    const len = dv.getUint32(at, true);
    if (at + 8 + len > u8.byteLength) throw new SacError('GLB BIN chunk past the end of the file');
    bin = u8.subarray(at + 8, at + 8 + len);
  }
  return { json, bin };
}

/** Error thrown by the decoder; `message` is the decoder's own description. */
export class SacError extends Error {
  constructor(message) {
    super(message);
    this.name = 'SacError';
  }
}

async function wasmBytes(source) {
  if (source instanceof WebAssembly.Module) return source;
  if (source instanceof ArrayBuffer || ArrayBuffer.isView(source)) return source;
  const url = source ?? new URL('./sac_decoder.wasm', import.meta.url);
  const href = url instanceof URL ? url : new URL(url, globalThis.location?.href ?? import.meta.url);
  if (href.protocol === 'file:') {
    // Node: fetch() cannot read file: URLs.
    const { readFile } = await import('node:fs/promises');
    return readFile(href);
  }
  const res = await fetch(href);
  if (!res.ok) throw new SacError(`cannot fetch ${href}: HTTP ${res.status}`);
  return res.arrayBuffer();
}

/**
 * Instantiate the decoder. `source`: URL / path of the .wasm (default: next to this module),
 * its bytes, or a compiled WebAssembly.Module. `options.meshopt`: a MeshoptDecoder (three.js's
 * `meshopt_decoder.module.js` or npm `meshoptimizer`), which opens files whose base mesh is
 * coded with EXT_meshopt_compression (gltf-sac's default); without it they fail to open.
 */
export async function loadDecoder(source, options = {}) {
  const bytes = await wasmBytes(source);
  const module = bytes instanceof WebAssembly.Module ? bytes : await WebAssembly.compile(bytes);
  const instance = await WebAssembly.instantiate(module, {});
  if (options.meshopt) await options.meshopt.ready;
  return new SacDecoder(instance.exports, options.meshopt);
}

export class SacDecoder {
  constructor(exports, meshopt = null) {
    this.x = exports;
    this.meshopt = meshopt;
  }

  /** `json` / `buffers` with the coded views the decoder reads decoded (when it has a meshopt). */
  _plainViews(json, buffers) {
    const coded = this.meshopt ? codedDecoderViews(json) : [];
    const decoded = new Map(coded.map((v) => [v, decodeMeshoptView(json, buffers, v, this.meshopt)]));
    return withDecodedViews(json, buffers, decoded);
  }

  /**
   * Run the opening work once on a small generated mesh (sac_warm_up), so that a fresh module's
   * eigen-solver and factorization are optimized by the engine before a real clip opens
   * (about 2 × faster opening after it). Returns the milliseconds it took.
   */
  warmUp() {
    const t = performance.now();
    if (this.x.sac_warm_up() < 0) throw this._lastError();
    return performance.now() - t;
  }

  /** Copy `bytes` into module memory; returns [ptr, len]. */
  _copyIn(bytes) {
    const u8 = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes.buffer ?? bytes, bytes.byteOffset ?? 0, bytes.byteLength);
    const len = u8.byteLength;
    if (len === 0) return [0, 0];
    const ptr = this.x.sac_alloc(len);
    if (!ptr) throw new SacError(`cannot allocate ${len} bytes in the decoder`);
    new Uint8Array(this.x.memory.buffer, ptr, len).set(u8);
    return [ptr, len];
  }

  _free(ptr, len) {
    if (ptr) this.x.sac_free(ptr, len);
  }

  _string(ptr, len) {
    return new TextDecoder().decode(new Uint8Array(this.x.memory.buffer, ptr, len));
  }

  _lastError() {
    return new SacError(this._string(this.x.sac_error_ptr(), this.x.sac_error_len()));
  }

  /** Open a GLB file (ArrayBuffer or Uint8Array). The bytes are copied. */
  openGLB(bytes) {
    if (this.meshopt) {
      const { json, bin } = parseGLB(bytes);
      if (codedDecoderViews(json).length) {
        const buffers = (json.buffers ?? []).map((b, i) =>
          i === 0 && b.uri == null ? bin ?? new Uint8Array(0) : new Uint8Array(0));
        return this.openGLTF(json, buffers);
      }
    }
    const [ptr, len] = this._copyIn(bytes);
    try {
      const h = this.x.sac_open_glb(ptr, len);
      if (!h) throw this._lastError();
      return new SacAsset(this, h);
    } finally {
      this._free(ptr, len);
    }
  }

  /**
   * Open a glTF document: `json` (string or object) and one ArrayBuffer / Uint8Array per entry
   * of its `buffers` (for a GLB, buffer 0 is the BIN chunk). Everything is copied.
   */
  openGLTF(json, buffers = []) {
    if (this.meshopt) {
      let parsed = json;
      if (typeof json === 'string') {
        try {
          parsed = JSON.parse(json);
        } catch (e) {
          throw new SacError(`glTF JSON: ${e.message}`);
        }
      }
      ({ json, buffers } = this._plainViews(parsed, buffers));
    }
    const text = new TextEncoder().encode(typeof json === 'string' ? json : JSON.stringify(json));
    const allocs = [];
    try {
      const [jp, jl] = this._copyIn(text);
      allocs.push([jp, jl]);
      const n = buffers.length;
      const table = n ? this.x.sac_alloc(8 * n) : 0;
      if (n && !table) throw new SacError('cannot allocate the buffer table');
      if (n) allocs.push([table, 8 * n]);
      const parts = buffers.map((b) => this._copyIn(b));
      allocs.push(...parts);
      // wasm32: pointers and usize are both 32-bit.
      const t = new Uint32Array(this.x.memory.buffer, table, 2 * n);
      parts.forEach(([p, l], k) => {
        t[k] = p;
        t[n + k] = l;
      });
      const h = this.x.sac_open_gltf(jp, jl, table, table + 4 * n, n);
      if (!h) throw this._lastError();
      return new SacAsset(this, h);
    } finally {
      for (const [p, l] of allocs) this._free(p, l);
    }
  }
}

/** One open asset: its clips and their frames. Call close() when done. */
export class SacAsset {
  constructor(dec, handle) {
    this.dec = dec;
    this.h = handle;
    const x = dec.x;
    /** Clip descriptions, in file order. */
    this.clips = JSON.parse(dec._string(x.sac_clips_json_ptr(handle), x.sac_clips_json_len(handle)));
    this.scratch = new Map(); // clip -> { pos, nrm, len } in module memory
  }

  _live() {
    if (!this.h) throw new SacError('asset is closed');
    return this.dec.x;
  }

  _scratch(clip) {
    let s = this.scratch.get(clip);
    if (!s) {
      const info = this.clips[clip];
      if (!info) throw new SacError(`no clip ${clip} (${this.clips.length} clips)`);
      const len = 3 * info.vertexCount;
      const x = this.dec.x;
      const bytes = Math.max(4 * len, 4);
      s = { pos: x.sac_alloc(bytes), nrm: x.sac_alloc(bytes), len, bytes };
      if (!s.pos || !s.nrm) throw new SacError('cannot allocate frame buffers');
      this.scratch.set(clip, s);
    }
    return s;
  }

  /**
   * Open clip `clip` now: derives (or reads) its basis and factors the solver, the slow step.
   * Frame calls do it on first use; call this to pay the cost at load time.
   */
  openClip(clip) {
    const x = this._live();
    if (x.sac_clip_open(this.h, clip) < 0) throw this.dec._lastError();
  }

  _out(clip, s, wantNormals, opts) {
    const mem = this.dec.x.memory.buffer; // re-read: memory may have grown
    const positions = opts.positions ?? new Float32Array(s.len);
    positions.set(new Float32Array(mem, s.pos, s.len));
    let normals = null;
    if (wantNormals) {
      normals = opts.normals instanceof Float32Array ? opts.normals : new Float32Array(s.len);
      normals.set(new Float32Array(mem, s.nrm, s.len));
    }
    return { positions, normals };
  }

  /**
   * Frame `frame` of clip `clip` (random access; sequential calls are cheapest). `opts`:
   * `positions` / `normals`: Float32Arrays to fill (3 × vertexCount); `normals: true` to get
   * new ones. Returns { positions, normals } (normals null unless asked for).
   */
  frame(clip, frame, opts = {}) {
    const x = this._live();
    const s = this._scratch(clip);
    const wantNormals = !!opts.normals;
    const r = x.sac_frame(this.h, clip, frame, s.pos, wantNormals ? s.nrm : 0, s.len);
    if (r < 0) throw this.dec._lastError();
    return this._out(clip, s, wantNormals, opts);
  }

  /** The next frame of clip `clip`: { index, positions, normals }, or null after the last. */
  next(clip, opts = {}) {
    const x = this._live();
    const s = this._scratch(clip);
    const wantNormals = !!opts.normals;
    const r = x.sac_next_frame(this.h, clip, s.pos, wantNormals ? s.nrm : 0, s.len);
    if (r === SAC_END) return null;
    if (r < 0) throw this.dec._lastError();
    return { index: r, ...this._out(clip, s, wantNormals, opts) };
  }

  /** Release the asset, its players and scratch buffers. */
  close() {
    if (!this.h) return;
    const x = this.dec.x;
    for (const s of this.scratch.values()) {
      x.sac_free(s.pos, s.bytes);
      x.sac_free(s.nrm, s.bytes);
    }
    this.scratch.clear();
    x.sac_close(this.h);
    this.h = 0;
  }
}

/**
 * The decoder in a Web Worker (web/sac-worker.js): opening a clip (the basis and the solver
 * factorization) and decoding frames run off the calling thread, so a page stays responsive
 * while a clip opens. Same calls as SacDecoder, each returning a promise:
 *
 *   const sac = await loadWorkerDecoder();            // starts the worker, compiles the module
 *   const asset = await sac.openGLB(bytes);            // bytes are copied to the worker
 *   await asset.openClip(0);                           // optional: pay the open cost now
 *   const { positions, normals } = await asset.frame(0, 10, { normals: true });
 *   asset.close(); sac.terminate();
 *
 * Browsers only (module workers); Node keeps the synchronous `loadDecoder()`. `source`: URL of
 * the .wasm (default: next to this module), or its bytes. `options.warmUp` (default true): the
 * worker runs SacDecoder.warmUp() before the promise resolves; a URL instead opens and decodes
 * that (small) GLB; false skips it. Warm-up failures are ignored. `options.meshopt`: URL of an
 * ES module exporting `MeshoptDecoder` (three.js's `libs/meshopt_decoder.module.js`), which the
 * worker loads to open files whose base mesh is meshopt-coded (see loadDecoder); the three.js
 * plugin needs none (GLTFLoader decodes those views).
 */
export async function loadWorkerDecoder(source, options = {}) {
  const worker = new Worker(new URL('./sac-worker.js', import.meta.url), { type: 'module' });
  const dec = new SacWorkerDecoder(worker);
  const wasm = source ?? new URL('./sac_decoder.wasm', import.meta.url).href;
  const meshopt = options.meshopt instanceof URL ? options.meshopt.href : options.meshopt;
  await dec._call('init', { wasm: wasm instanceof URL ? wasm.href : wasm, meshopt });
  // A fresh module runs in the engine's baseline tier until its hot functions are recompiled:
  // warming up in the worker (while the real file downloads) makes the real open ~2 × faster.
  const warm = options.warmUp ?? true;
  if (warm) {
    const args = warm === true ? {} : { url: new URL(warm, globalThis.location?.href).href };
    dec.warmUpMs = (await dec._call('warmUp', args).catch(() => null))?.ms ?? null;
  }
  return dec;
}

export class SacWorkerDecoder {
  constructor(worker) {
    this.worker = worker;
    this.async = true;
    this.pending = new Map();
    this.nextId = 1;
    worker.onmessage = (ev) => {
      const { id, ok, value, error } = ev.data;
      const p = this.pending.get(id);
      if (!p) return;
      this.pending.delete(id);
      if (ok) p.resolve(value);
      else p.reject(new SacError(error));
    };
    worker.onerror = (ev) => {
      const e = new SacError(`decoder worker failed: ${ev.message ?? 'error'}`);
      for (const p of this.pending.values()) p.reject(e);
      this.pending.clear();
    };
  }

  _call(op, args = {}, transfer = []) {
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject });
      this.worker.postMessage({ id, op, ...args }, transfer);
    });
  }

  /** Open a GLB (ArrayBuffer or Uint8Array, copied to the worker). */
  async openGLB(bytes) {
    const r = await this._call('openGLB', { bytes });
    return new SacWorkerAsset(this, r.asset, r.clips);
  }

  /** Open a glTF document: `json` (string or object) and its buffers (copied to the worker). */
  async openGLTF(json, buffers = []) {
    const text = typeof json === 'string' ? json : JSON.stringify(json);
    const r = await this._call('openGLTF', { json: text, buffers });
    return new SacWorkerAsset(this, r.asset, r.clips);
  }

  /** web/sac-bench.js's measurement, run inside the worker. */
  bench(bytes, passes = 3) {
    return this._call('bench', { bytes, passes });
  }

  /** Stop the worker; pending calls fail. */
  terminate() {
    this.worker.terminate();
    const e = new SacError('decoder worker terminated');
    for (const p of this.pending.values()) p.reject(e);
    this.pending.clear();
  }
}

/** An asset open in the worker; every method returns a promise. */
export class SacWorkerAsset {
  constructor(dec, handle, clips) {
    this.dec = dec;
    this.h = handle;
    this.async = true;
    /** Clip descriptions, in file order (as SacAsset.clips). */
    this.clips = clips;
  }

  _live() {
    if (!this.h) throw new SacError('asset is closed');
  }

  /** Open clip `clip` (basis + factorization) in the worker; resolves to { ms }. */
  async openClip(clip) {
    this._live();
    return this.dec._call('openClip', { asset: this.h, clip });
  }

  /** Frame `frame` of clip `clip`: { index, positions, normals, ms } (ms: decode time in the worker). */
  async frame(clip, frame, opts = {}) {
    this._live();
    return this.dec._call('frame', { asset: this.h, clip, frame, normals: !!opts.normals });
  }

  /** The next frame of clip `clip`, or null after the last. */
  async next(clip, opts = {}) {
    this._live();
    return this.dec._call('next', { asset: this.h, clip, normals: !!opts.normals });
  }

  close() {
    if (!this.h) return;
    this.dec._call('close', { asset: this.h }).catch(() => {});
    this.h = 0;
  }
}
