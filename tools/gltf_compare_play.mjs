#!/usr/bin/env node
// Play a glTF asset's clips in three.js (GLTFLoader + AnimationMixer in Node, no DOM) and write
// the world-space vertex positions of its meshes at the requested times: the poses the
// gltfpack comparison (`cargo run --release -p sac-bench --bin gltf_compare`) measures. A file
// with EXT_spectral_animation is loaded with the SpectralAnimationPlugin (web/, the WebAssembly
// decoder, default options); EXT_meshopt_compression / KHR_mesh_quantization (gltfpack -cc)
// with three's MeshoptDecoder. Positions are computed as tools/three_eval.mjs computes them
// (Mesh.getVertexPosition: morphed and skinned on the CPU, times matrixWorld).
//
//   node tools/gltf_compare_play.mjs FILE REQUEST.json OUT.f32
//
// REQUEST.json: {"clips": [{"index": i, "name": "...", "times": [t, ...]}, ...],
//                "byName": bool, "streams": [{"node", "mesh", "primitive"}, ...] (optional),
//                "interpolation": the plugin's option (default "auto")}
// A clip plays, on a freshly parsed scene, the animation at `index` (byName false: the
// source), or every animation named `name` (byName true: a converted file, where the plugin
// adds one AnimationClip per stream beside the asset's own animation of that name; when no
// animation has the name, the one at `index`). Objects: the mesh instances `streams` names
// (node, mesh, primitive), in that order, else every mesh of the scene in traversal order.
// OUT.f32: per clip, per time, per object its positions (x y z float32 per vertex).
// stdout: {"clips": [{"name", "animations": number of clips played, "objects":
//           [{"node", "mesh", "primitive", "count"}]}]}

import { openSync, writeSync, closeSync } from "node:fs";
import { readFile } from "node:fs/promises";
import path from "node:path";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { MeshoptDecoder } from "three/examples/jsm/libs/meshopt_decoder.module.js";
import { loadFile, nodeOf } from "./three_eval.mjs";

function hasExtension(buf, name) {
  const text = buf.readUInt32LE(0) === 0x46546c67 ? buf.subarray(20, 20 + buf.readUInt32LE(12)) : buf;
  return JSON.parse(text.toString("utf8")).extensionsUsed?.includes(name) ?? false;
}

let decoder = null;
async function parse(buf, dir, plugin, interpolation) {
  const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
  if (plugin) {
    const { loadDecoder } = await import("../web/sac-decoder.js");
    const { SpectralAnimationPlugin } = await import("../web/three-spectral-animation.js");
    decoder ??= await loadDecoder();
    loader.register((parser) => new SpectralAnimationPlugin(parser, { decoder, interpolation }));
  }
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  return new Promise((resolve, reject) => loader.parse(ab, dir, resolve, reject));
}

function objects(gltf, streams) {
  const meshes = [];
  gltf.scene.traverse((o) => o.isMesh && meshes.push(o));
  const key = (o) => {
    const a = gltf.parser.associations.get(o) ?? {};
    return { node: nodeOf(gltf.parser, o) ?? -1, mesh: a.meshes ?? -1, primitive: a.primitives ?? 0 };
  };
  const all = meshes.map((o) => ({ obj: o, ...key(o) }));
  if (!streams) return all;
  return streams.map((s) => {
    const hit = all.find((m) => m.node === s.node && m.mesh === s.mesh && m.primitive === s.primitive);
    if (!hit) throw new Error(`no mesh instance node ${s.node} mesh ${s.mesh} primitive ${s.primitive}`);
    return hit;
  });
}

async function playClip(buf, file, plugin, req, request, out) {
  const gltf = await parse(buf, path.dirname(file) + "/", plugin, request.interpolation ?? "auto");
  let clips = request.byName ? gltf.animations.filter((a) => a.name === req.name) : [];
  if (clips.length === 0 && gltf.animations[req.index]) clips = [gltf.animations[req.index]];
  const objs = objects(gltf, request.streams);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const actions = clips.map((c) => {
    const a = mixer.clipAction(c);
    a.setLoop(THREE.LoopOnce, 1);
    a.clampWhenFinished = true;
    return a;
  });
  const v = new THREE.Vector3();
  const total = objs.reduce((s, o) => s + o.obj.geometry.attributes.position.count, 0);
  const frame = new Float32Array(3 * total);
  for (const t of req.times) {
    for (const a of actions) {
      a.reset();
      a.play();
    }
    mixer.setTime(t);
    gltf.scene.updateMatrixWorld(true);
    let k = 0;
    for (const { obj } of objs) {
      const n = obj.geometry.attributes.position.count;
      for (let i = 0; i < n; i++) {
        obj.getVertexPosition(i, v);
        v.applyMatrix4(obj.matrixWorld);
        frame[k++] = v.x;
        frame[k++] = v.y;
        frame[k++] = v.z;
      }
    }
    writeSync(out, new Uint8Array(frame.buffer));
  }
  gltf.userData.spectralAnimation?.asset.close();
  return {
    name: req.name,
    animations: clips.length,
    objects: objs.map(({ obj, node, mesh, primitive }) => ({
      node,
      mesh,
      primitive,
      count: obj.geometry.attributes.position.count,
    })),
  };
}

async function main() {
  const [file, reqFile, outFile] = process.argv.slice(2);
  if (!outFile) {
    console.error("usage: node tools/gltf_compare_play.mjs FILE REQUEST.json OUT.f32");
    process.exit(2);
  }
  const buf = await loadFile(file);
  const plugin = hasExtension(buf, "EXT_spectral_animation");
  const request = JSON.parse(await readFile(reqFile, "utf8"));
  const out = openSync(outFile, "w");
  const clips = [];
  for (const req of request.clips) clips.push(await playClip(buf, file, plugin, req, request, out));
  closeSync(out);
  process.stdout.write(JSON.stringify({ clips }));
}

main().catch((e) => {
  console.error(e && e.stack ? e.stack : String(e));
  process.exit(1);
});
