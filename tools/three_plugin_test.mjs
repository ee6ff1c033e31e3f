// three.js GLTFLoader + SpectralAnimationPlugin in Node (no rendering): each clip plays
// through an AnimationMixer and the geometry's positions/normals match the native decoder
// (streams with normals "morphTargets": the loaded normals stay and the morph weights play).
//
//   node tools/three_plugin_test.mjs FILE.glb NATIVE.f32 [...]
//
// NATIVE.f32 as for tools/wasm_node_test.mjs. Bound: 1e-5 of the bounding-box diagonal.
import { readFile } from 'node:fs/promises';
import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { MeshoptDecoder } from 'three/examples/jsm/libs/meshopt_decoder.module.js';
import { loadDecoder } from '../web/sac-decoder.js';
import { SpectralAnimationPlugin } from '../web/three-spectral-animation.js';
import { diagonal, maxAbsDiff } from './frame_compare.mjs';

const args = process.argv.slice(2);
if (args.length < 2 || args.length % 2) {
  console.error('usage: three_plugin_test.mjs FILE.glb NATIVE.f32 ...');
  process.exit(2);
}
const sac = await loadDecoder();
let failures = 0;
const fail = (m) => {
  console.error(`FAIL ${m}`);
  failures++;
};

function parse(buf, interpolation) {
  const loader = new GLTFLoader();
  loader.setMeshoptDecoder(MeshoptDecoder); // EXT_meshopt_compression (gltf-sac's default output)
  loader.register((parser) => new SpectralAnimationPlugin(parser, { decoder: sac, interpolation }));
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  return new Promise((resolve, reject) => loader.parse(ab, '', resolve, reject));
}

for (let a = 0; a < args.length; a += 2) {
  const file = args[a];
  const glb = await readFile(file);
  const native = new Float32Array((await readFile(args[a + 1])).buffer.slice(0));
  for (const interpolation of ['step', 'linear']) {
    const gltf = await parse(glb, interpolation);
    const clip = gltf.animations.find((c) => c.userData.spectralAnimation);
    if (!clip) {
      fail(`${file}: no spectral AnimationClip`);
      continue;
    }
    const info = clip.userData.spectralAnimation;
    const F = info.frameCount;
    const n = 3 * info.vertexCount;
    const first = info.firstFrame ?? 0;
    const expectDuration = (F - 1 - first) / info.frameRate;
    if (Math.abs(clip.duration - expectDuration) > 1e-6) fail(`${file}: duration ${clip.duration}, expected ${expectDuration}`);
    const obj = gltf.userData.spectralAnimation.clips[0].objects[0];
    if (!obj) {
      fail(`${file}: the clip drives no mesh`);
      continue;
    }
    const diag = diagonal(native.subarray(0, n));
    const mixer = new THREE.AnimationMixer(gltf.scene);
    const action = mixer.clipAction(clip);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    action.play();
    let worstP = 0;
    let worstN = 0;
    // normals: "morphTargets": the plugin leaves the normal attribute as loaded (the morph
    // normals apply in three's shader) and the clip carries the morph weights tracks
    const own = info.normals === 'morphTargets';
    const loadedNormals = own ? obj.geometry.getAttribute('normal').array.slice() : null;
    const weightTracks = clip.tracks.filter((t) => t.name.endsWith('.morphTargetInfluences'));
    if (own && !(weightTracks.length > 0 && obj.geometry.morphAttributes.normal?.length > 0)) {
      fail(`${file}: normals "morphTargets" but no morph normals / weights tracks`);
    }
    let influencesMoved = false;
    const frameAt = (k) => native.subarray(k * n, (k + 1) * n);
    const normalAt = (k) => native.subarray((F + k) * n, (F + k + 1) * n);
    // Before playing, the mesh shows frame 0 (the base mesh the primitive stores).
    worstP = Math.max(worstP, maxAbsDiff(obj.geometry.getAttribute('position').array, frameAt(0)) / diag);
    for (let i = first; i < F; i++) {
      // Mid-frame under STEP (the key time itself may round either way in float32); exact key
      // times under LINEAR, where the track maps time to the fractional frame index.
      const k = i - first;
      const t = interpolation === 'step' ? (k + 0.5) / info.frameRate : k / info.frameRate;
      action.reset();
      mixer.setTime(Math.min(t, clip.duration));
      const p = obj.geometry.getAttribute('position').array;
      const nr = obj.geometry.getAttribute('normal')?.array;
      worstP = Math.max(worstP, maxAbsDiff(p, frameAt(i)) / diag);
      if (nr) worstN = Math.max(worstN, maxAbsDiff(nr, own ? loadedNormals : normalAt(i)));
      if (own && obj.morphTargetInfluences.some((w) => w !== 0)) influencesMoved = true;
    }
    if (interpolation === 'linear' && F > first + 2) {
      // Half-way between the clip's second and third frames: the mean of both.
      const f = first + 1;
      action.reset();
      mixer.setTime(1.5 / info.frameRate);
      const p = obj.geometry.getAttribute('position').array;
      const mid = frameAt(f).map((x, k) => 0.5 * (x + frameAt(f + 1)[k]));
      const d = maxAbsDiff(p, mid) / diag;
      if (!(d <= 1e-5)) fail(`${file}: linear half-frame differs from the blend by ${d}`);
    }
    console.log(
      `${file} (${interpolation}): ${F - first} frames through AnimationMixer, max position error ` +
        `${worstP.toExponential(2)} × diagonal, max normal error ${worstN.toExponential(2)}`,
    );
    if (own && !influencesMoved) fail(`${file} (${interpolation}): morph weights never moved`);
    if (!(worstP <= 1e-5)) fail(`${file} (${interpolation}): positions off by ${worstP} of the diagonal`);
    if (!(worstN <= 1e-4)) fail(`${file} (${interpolation}): normals off by ${worstN}`);
    gltf.userData.spectralAnimation.asset.close();
  }
}
if (failures) {
  console.error(`${failures} failure(s)`);
  process.exit(1);
}
console.log('three.js plugin plays the native frames');
