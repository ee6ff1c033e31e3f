#!/usr/bin/env node
// Evaluate glTF animations with three.js (GLTFLoader + AnimationMixer, in Node, no DOM) and
// print CPU-skinned / morphed vertex positions as JSON: the reference gltf-sac's baker is
// checked against (tests/bake.rs).
//
//   node tools/three_eval.mjs <file.glb|file.gltf> <request.json>
//
// request.json: {"clips": [{"index": <animation index>, "times": [t...],
//                           "streams": [{"node": n, "mesh": m, "primitive": p}, ...]}, ...]}
// stdout:       {"clips": [{"index", "name", "streams": [{"node", "mesh", "primitive",
//                 "found", "skinned", "nodeWorldIdentity", "frames": [[x, y, z, x, y, z, ...], ...]}]}]}
//
// Positions are where three.js renders them: for skinned meshes SkinnedMesh.getVertexPosition
// (morph, then bone transforms; GLTFLoader binds with an identity bind matrix), which is the
// glTF spec's world space as long as the skinned mesh node's own world matrix is the identity
// (three.js applies that matrix on top, the spec ignores it: "nodeWorldIdentity" says whether
// they agree); for other meshes getVertexPosition (morphed) times the node's matrixWorld.
// Each clip is played on a freshly parsed scene, so nodes it does not animate are at rest.
// Image / texture failures (no DOM in Node) are ignored.

import { readFile } from "node:fs/promises";
import path from "node:path";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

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

function parse(buf, dir) {
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength);
  return new Promise((resolve, reject) => new GLTFLoader().parse(ab, dir, resolve, reject));
}

async function loadFile(file) {
  let buf = await readFile(file);
  // .gltf with external buffers: inline them as data URIs (no fetch of file: URLs in Node).
  if (!file.toLowerCase().endsWith(".glb")) {
    const json = JSON.parse(buf.toString("utf8"));
    for (const b of json.buffers || []) {
      if (b.uri && !b.uri.startsWith("data:")) {
        const bin = await readFile(path.join(path.dirname(file), decodeURIComponent(b.uri)));
        b.uri = "data:application/octet-stream;base64," + bin.toString("base64");
      }
    }
    // Images are not needed for geometry; drop them so nothing tries to fetch.
    delete json.images;
    delete json.textures;
    for (const m of json.materials || []) {
      for (const k of Object.keys(m)) if (k.endsWith("Texture")) delete m[k];
      if (m.pbrMetallicRoughness) {
        delete m.pbrMetallicRoughness.baseColorTexture;
        delete m.pbrMetallicRoughness.metallicRoughnessTexture;
      }
    }
    buf = Buffer.from(JSON.stringify(json));
  }
  return buf;
}

function nodeOf(parser, o) {
  const a = parser.associations.get(o);
  if (a && a.nodes !== undefined) return a.nodes;
  const p = o.parent && parser.associations.get(o.parent);
  return p && p.nodes !== undefined ? p.nodes : undefined;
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
    const clip = gltf.animations[req.index];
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
    const action = mixer.clipAction(clip);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    for (const t of req.times) {
      action.reset();
      action.play();
      mixer.setTime(t);
      gltf.scene.updateMatrixWorld(true);
      for (const s of streams) {
        const o = s.obj;
        if (!o) continue;
        const n = o.geometry.attributes.position.count;
        const f = new Array(3 * n);
        for (let i = 0; i < n; i++) {
          o.getVertexPosition(i, v);
          if (!o.isSkinnedMesh) v.applyMatrix4(o.matrixWorld);
          f[3 * i] = v.x;
          f[3 * i + 1] = v.y;
          f[3 * i + 2] = v.z;
        }
        s.frames.push(f);
        s.nodeWorldIdentity = isIdentity(o.matrixWorld);
      }
    }
    out.clips.push({
      index: req.index,
      name: clip.name,
      streams: streams.map(({ obj, ...rest }) => rest),
    });
  }
  process.stdout.write(JSON.stringify(out));
}

main().catch((e) => {
  origError(e && e.stack ? e.stack : String(e));
  process.exit(1);
});
