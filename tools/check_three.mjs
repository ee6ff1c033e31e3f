#!/usr/bin/env node
// Load files with three.js's GLTFLoader (in Node, no browser) and check what a viewer gets.
//
//   node tools/check_three.mjs <file.glb>...
//
// Images are dropped before loading (no DOM in Node to decode them; geometry and animation do
// not need them), as in tools/three_eval.mjs. Every file must load and contain at least one mesh with a non-empty position attribute.
// A decoded morph-target export (`gltf-sac decode`: targets named <clip>_0000, ...) must also
// play: for each weights track (on its own node's mesh), an AnimationMixer set to key time f
// gives influences one-hot on the clip's first target + f, and halfway to the next key holds
// that target (STEP) or blends the two evenly (LINEAR).
// Exit status 1 on any failure.

import { readFile } from "node:fs/promises";
import path from "node:path";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { MeshoptDecoder } from "three/examples/jsm/libs/meshopt_decoder.module.js";

// Silence texture-loading noise: images cannot be decoded without a DOM.
const origError = console.error;
console.error = (...a) => {
  const s = a.map(String).join(" ");
  if (/texture|image|createImageBitmap|document is not defined|self is not defined/i.test(s)) return;
  origError(...a);
};
console.warn = () => {};
// Node has no ProgressEvent; FileLoader (data: URIs of .gltf buffers) creates them.
if (typeof globalThis.ProgressEvent === "undefined") {
  globalThis.ProgressEvent = class ProgressEvent extends Event {
    constructor(type, init = {}) {
      super(type);
      Object.assign(this, init);
    }
  };
}

// Images are not needed for geometry and cannot be decoded without a DOM: drop textures and
// images, and give every material no texture references (materials keep their indices).
function stripImages(json) {
  delete json.images;
  delete json.textures;
  delete json.samplers;
  if (json.materials) json.materials = json.materials.map((m) => ({ name: m.name }));
  if (json.extensionsRequired) {
    json.extensionsRequired = json.extensionsRequired.filter((e) => !/texture/i.test(e));
  }
}

async function loadFile(file) {
  const buf = await readFile(file);
  if (buf.readUInt32LE(0) === 0x46546c67) {
    // GLB: rewrite the JSON chunk, keep the other chunks.
    const jsonLen = buf.readUInt32LE(12);
    const json = JSON.parse(buf.subarray(20, 20 + jsonLen).toString("utf8"));
    stripImages(json);
    let text = Buffer.from(JSON.stringify(json));
    const pad = (4 - (text.length % 4)) % 4;
    text = Buffer.concat([text, Buffer.alloc(pad, 0x20)]);
    const rest = buf.subarray(20 + jsonLen);
    const head = Buffer.alloc(20);
    head.writeUInt32LE(0x46546c67, 0);
    head.writeUInt32LE(2, 4);
    head.writeUInt32LE(20 + text.length + rest.length, 8);
    head.writeUInt32LE(text.length, 12);
    head.writeUInt32LE(0x4e4f534a, 16);
    return Buffer.concat([head, text, rest]);
  }
  // .gltf with external buffers: inline them as data URIs (no fetch of file: URLs in Node).
  const json = JSON.parse(buf.toString("utf8"));
  for (const b of json.buffers || []) {
    if (b.uri && !b.uri.startsWith("data:")) {
      const bin = await readFile(path.join(path.dirname(file), decodeURIComponent(b.uri)));
      b.uri = "data:application/octet-stream;base64," + bin.toString("base64");
    }
  }
  stripImages(json);
  return Buffer.from(JSON.stringify(json));
}

function parse(buf) {
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  // EXT_meshopt_compression: gltf-sac's default output and gltfpack -cc
  const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
  return new Promise((resolve, reject) => loader.parse(ab, "", resolve, reject));
}

async function check(file) {
  const gltf = await parse(await loadFile(file));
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
      // the track's node: a mesh, or a group of one mesh per primitive
      const node = gltf.scene.getObjectByName(track.name.slice(0, -".morphTargetInfluences".length));
      const own = [];
      node?.traverse((o) => {
        if (o.isMesh && o.morphTargetInfluences?.length === n && (o === node || o.parent === node)) own.push(o);
      });
      const mesh = own[0];
      if (!mesh) throw new Error(`no mesh with ${n} morph targets for track ${track.name}`);
      // one-hot playback is what `gltf-sac decode` writes (targets <clip>_0000, <clip>_0001,
      // ...: key f of a clip shows its target offset + f); a source asset's own morph
      // animation only has to load
      const names = Object.keys(mesh.morphTargetDictionary ?? {});
      if (names.length === 0 || !names.every((t) => /_\d{4}$/.test(t))) continue;
      let first = -1;
      for (let f = 0; f < times.length; f++) {
        // a finished LoopOnce action stays paused at its end: restart it for every key
        action.reset();
        action.play();
        mixer.setTime(times[f]);
        const w = mesh.morphTargetInfluences;
        const hot = w.findIndex((x) => Math.abs(x - 1) <= 1e-6);
        if (f === 0) first = hot;
        if (hot < 0 || hot !== first + f) {
          throw new Error(`${track.name} key ${f}: target ${hot} at 1, expected ${first + f}`);
        }
        for (let k = 0; k < n; k++) {
          if (k !== hot && Math.abs(w[k]) > 1e-6) {
            throw new Error(`${track.name} key ${f}: influence[${k}] = ${w[k]}`);
          }
        }
      }
      // halfway between two keys: STEP holds the earlier frame, LINEAR blends the two evenly
      const step = track.getInterpolation() === THREE.InterpolateDiscrete;
      for (let f = 0; f + 1 < times.length; f++) {
        action.reset();
        action.play();
        mixer.setTime((times[f] + times[f + 1]) / 2);
        const w = mesh.morphTargetInfluences;
        const [a, b] = [w[first + f], w[first + f + 1]];
        const want = step ? [1, 0] : [0.5, 0.5];
        if (Math.abs(a - want[0]) > 1e-4 || Math.abs(b - want[1]) > 1e-4) {
          throw new Error(`${track.name} between keys ${f} and ${f + 1}: ${a}, ${b} (${step ? "STEP" : "LINEAR"})`);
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
