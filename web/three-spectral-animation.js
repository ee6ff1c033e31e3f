// three.js GLTFLoader plugin for EXT_spectral_animation.
//
//   import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
//   import { loadWorkerDecoder } from './sac-decoder.js';
//   import { SpectralAnimationPlugin } from './three-spectral-animation.js';
//   const sac = await loadWorkerDecoder();            // or loadDecoder(): same thread (Node)
//   const loader = new GLTFLoader();
//   loader.setMeshoptDecoder(MeshoptDecoder); // gltf-sac compresses static data by default
//   loader.register((parser) => new SpectralAnimationPlugin(parser, { decoder: sac }));
//   const gltf = await loader.loadAsync('model.glb');
//   const mixer = new THREE.AnimationMixer(gltf.scene);
//   mixer.clipAction(gltf.animations[0]).play();   // one AnimationClip per stream
//
// How a clip plays: each animated mesh gets a numeric property `spectralFrame<clip>`; the
// AnimationClip has one NumberKeyframeTrack on it (frame index over time: STEP keys at every
// frame, or two LINEAR keys so the value moves continuously). Setting the property makes the
// WebAssembly decoder write that frame's positions and normals straight into the geometry's
// attributes (between two frames under LINEAR: a blend of both, normals renormalized). So the
// GPU sees plain positions (no morph-target limits, memory of two frames per clip), and the
// frames are the decoder's own: this file never reconstructs anything itself.
//
// Options: `decoder` (a SacDecoder, a SacWorkerDecoder, or a promise of one, required; the
// worker keeps opening and decoding off the main thread), `interpolation` ('auto', the
// default: each stream's own `interpolation`, STEP unless the file says LINEAR; 'step' shows
// the decoded frames exactly; 'linear' blends every stream), `normals` (default true:
// the decoder's normals, computed on the glTF triangles, replace the NORMAL attribute each
// frame; meshes without NORMAL are flat-shaded by GLTFLoader and get none; a stream with
// `normals: "morphTargets"` keeps the primitive's own morphed normals, and the clip also
// carries the weights tracks of the asset's animation of the same name that drive them).
import * as THREE from 'three';
import { codedDecoderViews, withDecodedViews } from './sac-decoder.js';

export const EXTENSION_NAME = 'EXT_spectral_animation';

export class SpectralAnimationPlugin {
  constructor(parser, options = {}) {
    this.name = EXTENSION_NAME;
    this.parser = parser;
    this.options = { interpolation: 'auto', normals: true, ...options };
    if (!this.options.decoder) throw new Error('SpectralAnimationPlugin: options.decoder is required');
    if (!['auto', 'step', 'linear'].includes(this.options.interpolation)) {
      throw new Error(`SpectralAnimationPlugin: interpolation "${this.options.interpolation}" is not auto, step or linear`);
    }
  }

  /**
   * Starts opening the asset before GLTFLoader builds the scene: with the worker decoder the
   * clips' bases and factorizations are computed while three.js parses meshes and textures.
   */
  beforeRoot() {
    const parser = this.parser;
    const json = parser.json;
    if (!json.extensions?.[EXTENSION_NAME]) return null;
    this.opening = (async () => {
      const decoder = await this.options.decoder;
      // EXT_meshopt_compression's fallback buffer has no data to load (GLTFLoader would fail
      // on it); the views the decoder reads are never in it, so an empty buffer stands in.
      const buffers = await Promise.all(
        (json.buffers ?? []).map((b, i) =>
          b.extensions?.EXT_meshopt_compression?.fallback
            ? new ArrayBuffer(0)
            : parser.getDependency('buffer', i)),
      );
      // The base mesh and vertex map coded with EXT_meshopt_compression: GLTFLoader's own
      // meshopt decoder decodes those views (cached: the meshes reuse them), the decoder gets
      // them plain.
      const coded = codedDecoderViews(json);
      const views = await Promise.all(coded.map((v) => parser.getDependency('bufferView', v)));
      const plain = withDecodedViews(json, buffers, new Map(coded.map((v, k) => [v, views[k]])));
      const asset = await decoder.openGLTF(plain.json, plain.buffers);
      // Queued in the worker ahead of any frame request; errors surface on the first frame.
      // `opened[i]` resolves to { ms } (the worker's time to open clip i) or null.
      if (asset.async) asset.opened = asset.clips.map((_, i) => asset.openClip(i).catch(() => null));
      return asset;
    })();
    this.opening.catch(() => {}); // awaited (and reported) in afterRoot
    return null;
  }

  async afterRoot(result) {
    const parser = this.parser;
    const json = parser.json;
    if (!json.extensions?.[EXTENSION_NAME]) return;
    const asset = await this.opening;
    const t0 = performance.now();
    result.userData.spectralAnimation = { asset, clips: [] };

    const scenes = result.scenes?.length ? result.scenes : [result.scene];
    asset.clips.forEach((info, clipIndex) => {
      const targets = [];
      const seen = new Set();
      for (const scene of scenes) {
        scene.traverse((obj) => {
          if (!obj.isMesh || seen.has(obj)) return;
          const a = parser.associations.get(obj);
          if (!a || a.meshes !== info.mesh || a.primitives !== info.primitive) return;
          if (info.node != null) {
            const nodeOf = a.nodes ?? parser.associations.get(obj.parent)?.nodes;
            if (nodeOf !== info.node) return;
          }
          seen.add(obj);
          targets.push(obj);
        });
      }
      // Objects sharing one geometry would fight over its attributes: give each its own.
      const byGeometry = new Map();
      for (const obj of scenes.length ? allMeshes(scenes) : []) {
        byGeometry.set(obj.geometry, (byGeometry.get(obj.geometry) ?? 0) + 1);
      }
      // normals: "morphTargets": the primitive's own NORMAL + NORMAL morph targets (driven by
      // the asset's kept weights animation) shade the frames; the decoder's are not written.
      const desc = json.extensions[EXTENSION_NAME].streams?.[clipIndex];
      const own = (info.normals ?? desc?.normals) === 'morphTargets';
      const options = own ? { ...this.options, normals: false } : this.options;
      const player = new ClipPlayer(asset, clipIndex, info, options);
      const tracks = [];
      for (const obj of targets) {
        if (byGeometry.get(obj.geometry) > 1) obj.geometry = obj.geometry.clone();
        player.attach(obj);
        tracks.push(player.track(obj));
      }
      if (own) {
        // The asset's own animation of the same name drives the morph weights these normals
        // follow: its weights tracks join this clip as they are (the stream's frames follow the
        // source's timeline from time 0), so one action plays frames and normals.
        const src = result.animations.find((a) => a.name === info.name && !a.userData?.spectralAnimation);
        const weights = src ? src.tracks.filter((t) => t.name.endsWith('.morphTargetInfluences')) : [];
        for (const t of weights) tracks.push(t.clone());
      }
      const clip = new THREE.AnimationClip(info.name || `spectral ${clipIndex}`, info.duration, tracks);
      clip.userData = { spectralAnimation: { clip: clipIndex, ...info } };
      result.animations.push(clip);
      result.userData.spectralAnimation.clips.push({ info, clip, player, objects: targets });
    });
    noteMainThread(performance.now() - t0, 'setupMs');
  }
}

function allMeshes(scenes) {
  const out = [];
  for (const s of scenes) s.traverse((o) => o.isMesh && out.push(o));
  return out;
}

/**
 * The longest stretch of main-thread time the plugin itself took in one call (ms): setting up
 * the clips after GLTFLoader's parse, or writing a decoded frame into the geometries. With the
 * worker decoder that is all the plugin runs on the page's thread.
 */
export const mainThreadStats = { longestMs: 0, setupMs: 0, frameMs: 0, calls: 0 };
function noteMainThread(ms, kind = 'frameMs') {
  mainThreadStats.calls++;
  mainThreadStats.longestMs = Math.max(mainThreadStats.longestMs, ms);
  mainThreadStats[kind] = Math.max(mainThreadStats[kind], ms);
}

/**
 * Feeds one clip's decoded frames into the geometries it animates. With a synchronous decoder
 * (`loadDecoder()`) a frame is decoded when the mixer asks for it. With the worker decoder
 * (`loadWorkerDecoder()`) the mixer's request is sent to the worker and the geometry keeps the
 * last frame it has until the new one arrives (the base mesh while the clip opens); at most one
 * request per clip is in flight and only the newest wanted frame is fetched.
 */
export class ClipPlayer {
  constructor(asset, clip, info, options) {
    this.asset = asset;
    this.clip = clip;
    this.info = info;
    this.options = options;
    this.async = !!asset.async;
    this.property = `spectralFrame${clip}`;
    this.linear =
      options.interpolation === 'linear' ||
      (options.interpolation === 'auto' && info.interpolation === 'LINEAR');
    this.n = 3 * info.vertexCount;
    this.cache = new Map(); // frame -> { positions, normals }, the last few decoded
    this.objects = [];
    // Worker mode: the wanted (fractional) frame, the one on screen, the request in flight.
    this.want = 0;
    this.shown = null;
    this.busy = false;
    this.waiters = [];
    this.error = null;
    /**
     * Worker mode: `firstFrameAt` (performance.now()) when the first frame after frame 0 was
     * written; `decodeMs` / `frames` the worker's decode time of the frame requests.
     */
    this.stats = { firstFrameAt: null, decodeMs: 0, frames: 0 };
  }

  /** Decoded frame `i` (positions and normals), from the two-frame cache when possible. */
  frame(i) {
    let f = this.cache.get(i);
    if (!f) {
      f = this.asset.frame(this.clip, i, { normals: true });
      this._keep(i, f);
    }
    return f;
  }

  _keep(i, f) {
    if (this.cache.size >= 3) this.cache.delete(this.cache.keys().next().value);
    this.cache.set(i, f);
  }

  attach(obj) {
    const geom = obj.geometry;
    const pos = geom.getAttribute('position');
    if (!pos || pos.count !== this.info.vertexCount) {
      throw new Error(
        `${EXTENSION_NAME}: mesh ${this.info.mesh} primitive ${this.info.primitive} has ` +
          `${pos?.count ?? 0} vertices, the clip ${this.info.vertexCount}`,
      );
    }
    // The decoder writes plain float positions; replace interleaved/quantized attributes (with
    // the worker, they start as the file's own base mesh until the first frame arrives).
    const plain = (attr) => {
      const flat = !attr.isInterleavedBufferAttribute && !attr.normalized && attr.array instanceof Float32Array;
      const a = new THREE.BufferAttribute(flat ? attr.array.slice(0, this.n) : new Float32Array(this.n), 3);
      if (!flat) for (let v = 0; v < attr.count; v++) a.setXYZ(v, attr.getX(v), attr.getY(v), attr.getZ(v));
      a.setUsage(THREE.DynamicDrawUsage);
      return a;
    };
    geom.setAttribute('position', plain(pos));
    if (this.options.normals && geom.getAttribute('normal')) geom.setAttribute('normal', plain(geom.getAttribute('normal')));
    let value = 0;
    Object.defineProperty(obj, this.property, {
      configurable: true,
      enumerable: true,
      get: () => value,
      set: (v) => {
        // The mixer sets the property on every update; only a new frame costs work.
        if (v === value) return;
        value = v;
        if (this.async) this.request(v);
        else this.show(obj, v);
      },
    });
    this.objects.push(obj);
    if (this.async) this.request(0);
    else this.show(obj, 0);
  }

  /** Frames needed for (fractional) frame `t`: [i0, i1, w]. */
  _frames(t) {
    const last = this.info.frameCount - 1;
    const x = Math.min(Math.max(Number.isFinite(t) ? t : 0, 0), last);
    const i0 = Math.min(Math.floor(x + 1e-6), last);
    const w = this.linear ? x - i0 : 0;
    return w <= 1e-6 || i0 >= last ? [i0, i0, 0] : [i0, i0 + 1, w];
  }

  /** Worker mode: ask for frame `t`; the geometry follows when the worker has it. */
  request(t) {
    this.want = t;
    this._pump();
  }

  /** Resolves once the geometry shows the last requested frame (worker mode; at once otherwise). */
  settled() {
    if (!this.async || (this.shown === this.want && !this.busy)) return Promise.resolve();
    if (this.error) return Promise.reject(this.error);
    return new Promise((resolve, reject) => this.waiters.push({ resolve, reject }));
  }

  _pump() {
    if (this.busy || this.error) return;
    const t = this.want;
    const [i0, i1] = this._frames(t);
    const missing = [i0, i1].find((i) => !this.cache.has(i));
    if (missing === undefined) {
      if (this.shown !== t) {
        const s = performance.now();
        for (const obj of this.objects) this.show(obj, t);
        this.shown = t;
        noteMainThread(performance.now() - s);
        if (i0 > 0 && this.stats.firstFrameAt === null) this.stats.firstFrameAt = performance.now();
      }
      const w = this.waiters;
      this.waiters = [];
      for (const p of w) p.resolve();
      return;
    }
    this.busy = true;
    this.asset.frame(this.clip, missing, { normals: true }).then(
      (f) => {
        this.busy = false;
        this.stats.decodeMs += f.ms ?? 0;
        this.stats.frames++;
        this._keep(missing, f);
        this._pump();
      },
      (e) => {
        this.busy = false;
        this.error = e;
        console.error(`${EXTENSION_NAME}: clip ${this.clip}: ${e.message}`);
        const w = this.waiters;
        this.waiters = [];
        for (const p of w) p.reject(e);
      },
    );
  }

  /** Show (fractional) frame `t` on `obj`: exact frames under STEP, a blend under LINEAR. */
  show(obj, t) {
    const [i0, i1, w] = this._frames(t);
    const geom = obj.geometry;
    const pa = geom.getAttribute('position');
    const na = this.options.normals ? geom.getAttribute('normal') : null;
    const a = this.frame(i0);
    if (i1 === i0) {
      pa.array.set(a.positions);
      if (na) na.array.set(a.normals);
    } else {
      const b = this.frame(i1);
      const p = pa.array;
      for (let k = 0; k < this.n; k++) p[k] = a.positions[k] + w * (b.positions[k] - a.positions[k]);
      if (na) {
        const q = na.array;
        for (let k = 0; k < this.n; k += 3) {
          const nx = a.normals[k] + w * (b.normals[k] - a.normals[k]);
          const ny = a.normals[k + 1] + w * (b.normals[k + 1] - a.normals[k + 1]);
          const nz = a.normals[k + 2] + w * (b.normals[k + 2] - a.normals[k + 2]);
          const len = Math.hypot(nx, ny, nz) || 1;
          q[k] = nx / len;
          q[k + 1] = ny / len;
          q[k + 2] = nz / len;
        }
      }
    }
    pa.needsUpdate = true;
    if (na) na.needsUpdate = true;
    geom.computeBoundingSphere(); // for frustum culling: the mesh moves
    geom.computeBoundingBox();
  }

  /**
   * The clip's track on `obj`: frame index over time. Frame f ≥ firstFrame plays at
   * (f − firstFrame) / frameRate s; frames before firstFrame are reference poses (glTF
   * conversions: frame 0 is the rest pose the primitive stores) that playback skips.
   */
  track(obj) {
    const { frameCount, frameRate } = this.info;
    const first = this.info.firstFrame ?? 0;
    const name = `${obj.uuid}.${this.property}`;
    if (this.linear) {
      const end = (frameCount - 1 - first) / frameRate;
      return new THREE.NumberKeyframeTrack(name, [0, end], [first, frameCount - 1], THREE.InterpolateLinear);
    }
    const keys = frameCount - first;
    const times = new Float32Array(keys);
    const values = new Float32Array(keys);
    for (let k = 0; k < keys; k++) {
      times[k] = k / frameRate;
      values[k] = first + k;
    }
    return new THREE.NumberKeyframeTrack(name, times, values, THREE.InterpolateDiscrete);
  }
}
