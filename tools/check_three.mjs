#!/usr/bin/env node
// Load files with three.js's GLTFLoader (in Node, no browser) and check what a viewer gets.
//
//   node tools/check_three.mjs <file.glb>...
//
// Every file must load and contain at least one mesh with a non-empty position attribute.
// A file with animations (the morph-target export) must also play: for each weights track,
// an AnimationMixer set to key time f must give morph influences one-hot on target f.
// Exit status 1 on any failure.

import { readFile } from "node:fs/promises";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

function parse(buf) {
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  return new Promise((resolve, reject) => new GLTFLoader().parse(ab, "", resolve, reject));
}

async function check(file) {
  const gltf = await parse(await readFile(file));
  const meshes = [];
  gltf.scene.traverse((o) => o.isMesh && meshes.push(o));
  if (meshes.length === 0) throw new Error("no mesh in the scene");
  for (const m of meshes) {
    if (!(m.geometry.attributes.position?.count > 0)) throw new Error("mesh without positions");
  }
  let played = 0;
  for (const clip of gltf.animations) {
    const mixer = new THREE.AnimationMixer(gltf.scene);
    const action = mixer.clipAction(clip);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true; // hold the last frame at t = duration instead of wrapping
    action.play();
    for (const track of clip.tracks) {
      if (!track.name.endsWith(".morphTargetInfluences")) continue;
      const times = track.times;
      const n = track.values.length / times.length;
      const mesh = meshes.find((m) => m.morphTargetInfluences?.length === n);
      if (!mesh) throw new Error(`no mesh with ${n} morph targets for track ${track.name}`);
      for (let f = 0; f < times.length; f++) {
        mixer.setTime(times[f]);
        const w = mesh.morphTargetInfluences;
        for (let k = 0; k < n; k++) {
          if (Math.abs(w[k] - (k === f ? 1 : 0)) > 1e-6) {
            throw new Error(`key ${f}: influence[${k}] = ${w[k]}`);
          }
        }
      }
      played++;
    }
  }
  const verts = meshes.reduce((s, m) => s + m.geometry.attributes.position.count, 0);
  return `${meshes.length} mesh(es), ${verts} vertices, ${gltf.animations.length} animation(s), ${played} morph track(s) checked`;
}

let failed = 0;
const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node tools/check_three.mjs <file.glb>...");
  process.exit(2);
}
for (const f of files) {
  try {
    console.log(`ok   ${f}: ${await check(f)}`);
  } catch (e) {
    failed++;
    console.log(`FAIL ${f}: ${e?.message ?? e}`);
  }
}
process.exit(failed ? 1 : 0);
