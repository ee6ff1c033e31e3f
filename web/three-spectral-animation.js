// three.js GLTFLoader plugin for EXT_spectral_animation.
//
//   import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
//   import { loadDecoder } from './sac-decoder.js';
//   import { SpectralAnimationPlugin } from './three-spectral-animation.js';
//   const sac = await loadDecoder();
//   const loader = new GLTFLoader();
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
// Options: `decoder` (a SacDecoder or a promise of one, required), `interpolation` ('auto',
// the default: each stream's own `interpolation`, STEP unless the file says LINEAR; 'step'
// shows the decoded frames exactly; 'linear' blends every stream), `normals` (default true:
// the decoder's normals, computed on the glTF triangles, replace the NORMAL attribute each
// frame; meshes without NORMAL are flat-shaded by GLTFLoader and get none; a stream with
// `normals: "morphTargets"` keeps the primitive's own morphed normals, and the clip also
// carries the weights tracks of the asset's animation of the same name that drive them).
import * as THREE from 'three';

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

  async afterRoot(result) {
    const parser = this.parser;
    const json = parser.json;
    if (!json.extensions?.[EXTENSION_NAME]) return;
    const decoder = await this.options.decoder;
    const buffers = await Promise.all(
      (json.buffers ?? []).map((_, i) => parser.getDependency('buffer', i)),
    );
    const asset = decoder.openGLTF(json, buffers);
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
        // follow: its weights tracks join this clip (shifted so that its first key is at the
        // clip's start, as the stream's first frame), so one action plays frames and normals.
        const src = result.animations.find((a) => a.name === info.name && !a.userData?.spectralAnimation);
        const weights = src ? src.tracks.filter((t) => t.name.endsWith('.morphTargetInfluences')) : [];
        const t0 = Math.min(...(src ? src.tracks.map((t) => t.times[0]) : [0]));
        for (const t of weights) tracks.push(t.clone().shift(-t0));
      }
      const clip = new THREE.AnimationClip(info.name || `spectral ${clipIndex}`, info.duration, tracks);
      clip.userData = { spectralAnimation: { clip: clipIndex, ...info } };
      result.animations.push(clip);
      result.userData.spectralAnimation.clips.push({ info, clip, player, objects: targets });
    });
  }
}

function allMeshes(scenes) {
  const out = [];
  for (const s of scenes) s.traverse((o) => o.isMesh && out.push(o));
  return out;
}

/** Feeds one clip's decoded frames into the geometries it animates. */
export class ClipPlayer {
  constructor(asset, clip, info, options) {
    this.asset = asset;
    this.clip = clip;
    this.info = info;
    this.options = options;
    this.property = `spectralFrame${clip}`;
    this.linear =
      options.interpolation === 'linear' ||
      (options.interpolation === 'auto' && info.interpolation === 'LINEAR');
    this.n = 3 * info.vertexCount;
    this.cache = new Map(); // frame -> { positions, normals }, the last two decoded
    this.objects = [];
  }

  /** Decoded frame `i` (positions and normals), from the two-frame cache when possible. */
  frame(i) {
    let f = this.cache.get(i);
    if (!f) {
      f = this.asset.frame(this.clip, i, { normals: true });
      if (this.cache.size >= 2) this.cache.delete(this.cache.keys().next().value);
      this.cache.set(i, f);
    }
    return f;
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
    // The decoder writes plain float positions; replace interleaved/quantized attributes.
    geom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(this.n), 3));
    geom.getAttribute('position').setUsage(THREE.DynamicDrawUsage);
    if (this.options.normals && geom.getAttribute('normal')) {
      geom.setAttribute('normal', new THREE.BufferAttribute(new Float32Array(this.n), 3));
      geom.getAttribute('normal').setUsage(THREE.DynamicDrawUsage);
    }
    let value = 0;
    Object.defineProperty(obj, this.property, {
      configurable: true,
      enumerable: true,
      get: () => value,
      set: (v) => {
        // The mixer sets the property on every update; only a new frame costs work.
        if (v === value) return;
        value = v;
        this.show(obj, v);
      },
    });
    this.objects.push(obj);
    this.show(obj, 0);
  }

  /** Show (fractional) frame `t` on `obj`: exact frames under STEP, a blend under LINEAR. */
  show(obj, t) {
    const last = this.info.frameCount - 1;
    const x = Math.min(Math.max(Number.isFinite(t) ? t : 0, 0), last);
    const i0 = Math.floor(x + 1e-6);
    const w = this.linear ? x - i0 : 0;
    const geom = obj.geometry;
    const pa = geom.getAttribute('position');
    const na = this.options.normals ? geom.getAttribute('normal') : null;
    const a = this.frame(Math.min(i0, last));
    if (w <= 1e-6 || i0 >= last) {
      pa.array.set(a.positions);
      if (na) na.array.set(a.normals);
    } else {
      const b = this.frame(i0 + 1);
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
