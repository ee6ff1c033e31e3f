#!/usr/bin/env node
// `gltf-sac decode` against its source, in three.js: both files are loaded with GLTFLoader and
// every clip of the source is played with an AnimationMixer, the decoded file's clip of the
// same name beside it, at the decoded clip's frame times (the input of its morph-weight
// samplers: the times the converter sampled). At each time the world-space vertex positions
// of every mesh instance (node, primitive: CPU morphing and skinning as three.js renders them,
// tools/three_eval.mjs) are compared, each decoded vertex with the source vertex at its rest
// position (the converter may reorder vertices).
//
//   node tools/decode_check.mjs [--max 0.035] [--json] SOURCE DECODED [SOURCE DECODED ...]
//
// Error of a clip: the largest vertex distance over its times and mesh instances, each
// instance's distance over the bounding-box diagonal of that instance in the source at the
// clip's first time. The pair fails (exit 1) when a source clip has no decoded clip of its
// name, an instance is missing or has another vertex count, or a clip's error exceeds --max
// (default 0.035: 3.5 % of the diagonal, above the converter's default residual bound of 3 %).
// Prints one line per clip: source, clip, frames, instances, error (percent of the diagonal).

import * as THREE from "three";
import { loadFile, parse, nodeOf } from "./three_eval.mjs";
import { diagonal } from "./frame_compare.mjs";
import path from "node:path";

function instances(gltf) {
  const out = new Map();
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    const a = gltf.parser.associations.get(o);
    const node = nodeOf(gltf.parser, o);
    if (!a || node === undefined) return;
    out.set(`${node}/${a.primitives ?? 0}`, o);
  });
  return out;
}

// World positions of every instance at each time of `clip` (by name; null: rest pose).
async function play(buf, file, name, times) {
  const gltf = await parse(buf, path.dirname(file) + "/");
  const clip = name === null ? null : gltf.animations.find((a) => a.name === name);
  if (name !== null && !clip) return null;
  const objs = instances(gltf);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const action = clip && mixer.clipAction(clip);
  if (action) {
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
  }
  const v = new THREE.Vector3();
  const frames = new Map([...objs.keys()].map((k) => [k, []]));
  for (const t of times) {
    if (action) {
      action.reset();
      action.play();
      mixer.setTime(t);
    }
    gltf.scene.updateMatrixWorld(true);
    for (const [k, o] of objs) {
      const n = o.geometry.attributes.position.count;
      const f = new Float64Array(3 * n);
      for (let i = 0; i < n; i++) {
        o.getVertexPosition(i, v);
        v.applyMatrix4(o.matrixWorld);
        f[3 * i] = v.x;
        f[3 * i + 1] = v.y;
        f[3 * i + 2] = v.z;
      }
      frames.get(k).push(f);
    }
  }
  return { frames, gltf };
}

// The frame times of decoded clip `name`: the inputs of its weights samplers (else of all).
function clipTimes(gltf, name) {
  const clip = gltf.animations.find((a) => a.name === name);
  if (!clip) return null;
  const ts = new Set();
  const weights = clip.tracks.filter((t) => t.name.endsWith(".morphTargetInfluences"));
  for (const t of weights.length ? weights : clip.tracks) for (const x of t.times) ts.add(x);
  return [...ts].sort((a, b) => a - b);
}

// For each instance, each decoded vertex's candidates among the source's vertices: those at
// its rest position (within 1e-4 of the diagonal; the nearest when none is). The converter
// reorders a baked primitive's vertices for compression, and split vertices (seams) share a
// rest position, so each clip's error takes the candidate nearest along the clip.
function candidates(sRest, dRest) {
  const out = new Map();
  for (const [k, [s]] of sRest.frames) {
    const dr = dRest.frames.get(k);
    if (!dr) continue;
    const d = dr[0];
    const tol = 1e-4 * (diagonal(s) || 1);
    const key = (x, y, z) => `${Math.floor(x / tol)},${Math.floor(y / tol)},${Math.floor(z / tol)}`;
    const grid = new Map();
    for (let j = 0; j < s.length / 3; j++) {
      const c = key(s[3 * j], s[3 * j + 1], s[3 * j + 2]);
      if (!grid.has(c)) grid.set(c, []);
      grid.get(c).push(j);
    }
    const lists = [];
    for (let i = 0; i < d.length / 3; i++) {
      const [x, y, z] = [d[3 * i], d[3 * i + 1], d[3 * i + 2]];
      const near = [];
      for (const dx of [-tol, 0, tol])
        for (const dy of [-tol, 0, tol])
          for (const dz of [-tol, 0, tol]) near.push(...(grid.get(key(x + dx, y + dy, z + dz)) ?? []));
      let list = near.filter((j) => Math.hypot(s[3 * j] - x, s[3 * j + 1] - y, s[3 * j + 2] - z) <= tol);
      if (list.length === 0) {
        let best = 0;
        let bestD = Infinity;
        for (let j = 0; j < s.length / 3; j++) {
          const e = Math.hypot(s[3 * j] - x, s[3 * j + 1] - y, s[3 * j + 2] - z);
          if (e < bestD) [best, bestD] = [j, e];
        }
        list = [best];
      }
      lists.push(list);
    }
    out.set(k, lists);
  }
  return out;
}

async function checkPair(src, dec, max) {
  const sbuf = await loadFile(src);
  const dbuf = await loadFile(dec);
  const sg = await parse(sbuf, path.dirname(src) + "/");
  const dg = await parse(dbuf, path.dirname(dec) + "/");
  const rows = [];
  const problems = [];
  const names = sg.animations.map((a) => a.name);
  const match = candidates(await play(sbuf, src, null, [0]), await play(dbuf, dec, null, [0]));
  for (const name of names) {
    const times = clipTimes(dg, name);
    if (!times) {
      problems.push(`clip "${name}": not in ${dec}`);
      continue;
    }
    const s = await play(sbuf, src, name, times);
    const d = await play(dbuf, dec, name, times);
    let worst = 0;
    let where = "";
    for (const [k, sf] of s.frames) {
      const df = d.frames.get(k);
      if (!df) {
        problems.push(`clip "${name}": instance node/primitive ${k} missing in ${dec}`);
        continue;
      }
      const diag = diagonal(sf[0]) || 1;
      // a kept primitive may merge vertices that quantize alike: fewer vertices, but every
      // source vertex must have one at its rest position
      const covered = new Set(match.get(k).flat()).size;
      const merged = df[0].length < sf[0].length && covered === sf[0].length / 3;
      if (df[0].length !== sf[0].length && !merged) {
        problems.push(
          `clip "${name}": instance ${k} has ${df[0].length / 3} vertices, the source ${sf[0].length / 3} (${covered} of them matched at rest)`,
        );
        continue;
      }
      const dist = (f, i, j) =>
        Math.hypot(sf[f][3 * j] - df[f][3 * i], sf[f][3 * j + 1] - df[f][3 * i + 1], sf[f][3 * j + 2] - df[f][3 * i + 2]);
      match.get(k).forEach((list, i) => {
        // the candidate nearest along the clip (its worst frame), then that vertex's error
        let j = list[0];
        let jWorst = Infinity;
        for (const c of list) {
          let w = 0;
          for (let f = 0; f < sf.length; f++) w = Math.max(w, dist(f, i, c));
          if (w < jWorst) [j, jWorst] = [c, w];
        }
        for (let f = 0; f < sf.length; f++) {
          const e = dist(f, i, j) / diag;
          if (!(e <= worst)) {
            worst = Number.isFinite(e) ? e : Infinity;
            where = `instance ${k} frame ${f} (t = ${times[f].toFixed(3)} s) vertex ${i} (source ${j})`;
          }
        }
      });
    }
    rows.push({ source: src, clip: name, frames: times.length, instances: s.frames.size, error: worst, where });
    if (!(worst <= max)) {
      problems.push(`clip "${name}": error ${(100 * worst).toFixed(2)} % of the diagonal > ${(100 * max).toFixed(2)} % at ${where}`);
    }
  }
  if (names.length === 0) problems.push(`${src}: no animation`);
  return { rows, problems };
}

async function main() {
  const args = process.argv.slice(2);
  let max = 0.035;
  let asJson = false;
  const files = [];
  for (let i = 0; i < args.length; i++) {
    if (args[i] === "--max") max = Number(args[++i]);
    else if (args[i] === "--json") asJson = true;
    else files.push(args[i]);
  }
  if (files.length === 0 || files.length % 2 || !(max > 0)) {
    console.error("usage: node tools/decode_check.mjs [--max 0.035] [--json] SOURCE DECODED [...]");
    process.exit(2);
  }
  let failed = 0;
  for (let i = 0; i < files.length; i += 2) {
    const { rows, problems } = await checkPair(files[i], files[i + 1], max);
    for (const r of rows) {
      if (asJson) console.log(JSON.stringify(r));
      else
        console.log(
          `${r.error <= max ? "ok  " : "FAIL"} ${path.basename(r.source)} "${r.clip}": ${r.frames} frames, ${r.instances} instances, max ${(100 * r.error).toFixed(3)} % of the diagonal`,
        );
    }
    for (const p of problems) console.log(`FAIL ${files[i]}: ${p}`);
    if (problems.length) failed++;
  }
  console.log(`${files.length / 2 - failed} of ${files.length / 2} decoded files play like their source (max ${(100 * max).toFixed(1)} % of the diagonal)`);
  process.exit(failed ? 1 : 0);
}

main().catch((e) => {
  console.error(e && e.stack ? e.stack : String(e));
  process.exit(1);
});
