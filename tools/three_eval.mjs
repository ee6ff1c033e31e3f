#!/usr/bin/env node
// Evaluate glTF animations with three.js (GLTFLoader + AnimationMixer, in Node, no DOM) and
// print CPU-skinned / morphed vertex positions as JSON: the reference gltf-sac's baker is
// checked against (tests/bake.rs).
//
//   node tools/three_eval.mjs <file.glb|file.gltf> <request.json>
//
// request.json: {"clips": [{"index": <animation index, -1: rest pose>, "times": [t...],
//                           "streams": [{"node": n, "mesh": m, "primitive": p}, ...]}, ...]}
//               optional "normals": true at the top level adds "normals" per stream.
// stdout:       {"clips": [{"index", "name", "streams": [{"node", "mesh", "primitive",
//                 "found", "skinned", "nodeWorldIdentity", "frames": [[x, y, z, x, y, z, ...], ...],
//                 "normals": [[x, y, z, ...], ...] (when requested and the mesh has normals)}]}]}
//
// Normals are what three.js's shaders shade with, computed the same way on the CPU: the
// normal attribute plus the morph influences times the morph normals (morphnormal_vertex),
// for a SkinnedMesh times bindMatrixInverse · Σ w · boneMatrix · bindMatrix as a direction
// (skinnormal_vertex, weights as normalized on load), then the object's normal matrix
// (inverse transpose of matrixWorld), normalized.
//
// Positions are where three.js renders them: Mesh.getVertexPosition (morphed, then for a
// SkinnedMesh bone-transformed into the mesh's local space: three's default AttachedBindMode
// uses bindMatrixInverse = inverse(matrixWorld), so rendering cancels the skinned node's own
// transform as the glTF spec says) times the object's matrixWorld. "nodeWorldIdentity" reports
// whether that node's world matrix is the identity.
// Each clip is played on a freshly parsed scene, so nodes it does not animate are at rest.
// Image / texture failures (no DOM in Node) are ignored.

import { readFile } from "node:fs/promises";
import path from "node:path";
import { pathToFileURL } from "node:url";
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

export function parse(buf, dir) {
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  // EXT_meshopt_compression: gltf-sac's default output and gltfpack -cc
  const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
  return new Promise((resolve, reject) => loader.parse(ab, dir, resolve, reject));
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

export async function loadFile(file) {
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

export function nodeOf(parser, o) {
  const a = parser.associations.get(o);
  if (a && a.nodes !== undefined) return a.nodes;
  const p = o.parent && parser.associations.get(o.parent);
  return p && p.nodes !== undefined ? p.nodes : undefined;
}

const _n = new THREE.Vector3();
const _m = new THREE.Vector3();
const _nm = new THREE.Matrix3();
const _skin = new THREE.Matrix4();
const _bone = new THREE.Matrix4();

// The world-space unit normal three.js shades vertex i of mesh o with (see the header).
function vertexNormal(o, i, out) {
  const g = o.geometry;
  out.fromBufferAttribute(g.attributes.normal, i);
  const morphs = g.morphAttributes.normal;
  if (morphs && o.morphTargetInfluences) {
    if (!g.morphTargetsRelative) {
      const sum = o.morphTargetInfluences.reduce((a, b) => a + b, 0);
      out.multiplyScalar(1 - sum);
    }
    for (let k = 0; k < morphs.length; k++) {
      const w = o.morphTargetInfluences[k];
      if (w === 0) continue;
      _m.fromBufferAttribute(morphs[k], i);
      out.addScaledVector(_m, w);
    }
  }
  if (o.isSkinnedMesh) {
    const sk = o.skeleton;
    const idx = g.attributes.skinIndex;
    const wt = g.attributes.skinWeight;
    _skin.set(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
    for (let k = 0; k < 4; k++) {
      const w = wt.getComponent(i, k);
      if (w === 0) continue;
      const j = idx.getComponent(i, k);
      _bone.multiplyMatrices(sk.bones[j].matrixWorld, sk.boneInverses[j]);
      for (let e = 0; e < 16; e++) _skin.elements[e] += w * _bone.elements[e];
    }
    _skin.premultiply(o.bindMatrixInverse).multiply(o.bindMatrix);
    out.transformDirection(_skin); // (normalizes: harmless, the normal matrix is linear)
  }
  _nm.getNormalMatrix(o.matrixWorld);
  return out.applyMatrix3(_nm).normalize();
}

function isIdentity(m) {
  const id = new THREE.Matrix4();
  return m.elements.every((x, i) => Math.abs(x - id.elements[i]) <= 1e-9 * (1 + Math.abs(x)));
}

async function main() {
  const [file, reqFile] = process.argv.slice(2);
  if (!file || !reqFile) {
    console.error("usage: node tools/three_eval.mjs <file.glb|file.gltf> <request.json>");
    process.exit(2);
  }
  const buf = await loadFile(file);
  const request = JSON.parse(await readFile(reqFile, "utf8"));
  const out = { clips: [] };
  const v = new THREE.Vector3();
  for (const req of request.clips) {
    const gltf = await parse(buf, path.dirname(file) + "/");
    const parser = gltf.parser;
    // index -1: the rest pose (no clip played).
    const clip = req.index >= 0 ? gltf.animations[req.index] : null;
    const meshes = [];
    gltf.scene.traverse((o) => o.isMesh && meshes.push(o));
    const streams = req.streams.map((s) => {
      const o = meshes.find((m) => {
        const a = parser.associations.get(m);
        return a && a.meshes === s.mesh && a.primitives === s.primitive && nodeOf(parser, m) === s.node;
      });
      return { ...s, obj: o, found: !!o, skinned: !!o?.isSkinnedMesh, frames: [] };
    });
    const mixer = new THREE.AnimationMixer(gltf.scene);
    const action = clip && mixer.clipAction(clip);
    if (action) {
      action.setLoop(THREE.LoopOnce, 1);
      action.clampWhenFinished = true;
    }
    for (const t of req.times) {
      if (action) {
        action.reset();
        action.play();
        mixer.setTime(t);
      }
      gltf.scene.updateMatrixWorld(true);
      for (const s of streams) {
        const o = s.obj;
        if (!o) continue;
        const n = o.geometry.attributes.position.count;
        const f = new Array(3 * n);
        for (let i = 0; i < n; i++) {
          o.getVertexPosition(i, v);
          v.applyMatrix4(o.matrixWorld);
          f[3 * i] = v.x;
          f[3 * i + 1] = v.y;
          f[3 * i + 2] = v.z;
        }
        s.frames.push(f);
        s.nodeWorldIdentity = isIdentity(o.matrixWorld);
        if (request.normals && o.geometry.attributes.normal) {
          const nf = new Array(3 * n);
          for (let i = 0; i < n; i++) {
            vertexNormal(o, i, _n);
            nf[3 * i] = _n.x;
            nf[3 * i + 1] = _n.y;
            nf[3 * i + 2] = _n.z;
          }
          (s.normals ??= []).push(nf);
        }
      }
    }
    out.clips.push({
      index: req.index,
      name: clip ? clip.name : "rest",
      streams: streams.map(({ obj, ...rest }) => rest),
    });
  }
  process.stdout.write(JSON.stringify(out));
}

// Run as a program; imported (tools/decode_check.mjs), only the helpers above are used.
if (process.argv[1] && import.meta.url === pathToFileURL(path.resolve(process.argv[1])).href) {
  main().catch((e) => {
    origError(e && e.stack ? e.stack : String(e));
    process.exit(1);
  });
}
