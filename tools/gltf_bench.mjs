#!/usr/bin/env node
// glTF-input benchmark table (BENCHMARKS.md, "glTF input"): per asset the source bytes, the
// gltf-sac output bytes, the same asset through `gltfpack -cc`, and the verify figures of the
// round trip (worst stream of the asset).
//
//   cargo build --release && node tools/gltf_bench.mjs [asset.glb ...]
//
// Without arguments: samples/*.glb and every animated glb/gltf of ../shared/data/khronos and
// ../shared/data/threejs that has a deformation (assets without one are listed as such).
// Outputs go to target/gltf-bench/sac/ (gltfpack's to target/gltf-bench/gltfpack/). Prints a
// Markdown table on stdout.

import { execFileSync, spawnSync } from "node:child_process";
import { existsSync, mkdirSync, readdirSync, statSync } from "node:fs";
import path from "node:path";

const root = path.resolve(path.dirname(new URL(import.meta.url).pathname), "..");
// GLTF_SAC: another build of the converter (the bytes are the same in every profile)
const bin = process.env.GLTF_SAC ?? path.join(root, "target/release/gltf-sac");
// GLTF_SAC_ARGS: conversion options, e.g. "-q medium" (split on spaces)
const extra = (process.env.GLTF_SAC_ARGS ?? "").split(" ").filter((a) => a !== "");
const pack = path.join(root, "node_modules/.bin/gltfpack");
const out = path.join(root, "target/gltf-bench/sac");
const packed_dir = path.join(root, "target/gltf-bench/gltfpack");
mkdirSync(out, { recursive: true });
mkdirSync(packed_dir, { recursive: true });

function assets() {
  const list = readdirSync(path.join(root, "samples"))
    .filter((f) => /\.glb$/.test(f))
    .sort()
    .map((f) => path.join(root, "samples", f));
  for (const d of ["khronos", "threejs"]) {
    const dir = path.join(root, "../shared/data", d);
    if (!existsSync(dir)) {
      console.error(`SKIPPED: ${dir} not found`);
      continue;
    }
    for (const a of readdirSync(dir).sort()) {
      const sub = path.join(dir, a);
      if (!statSync(sub).isDirectory()) continue;
      for (const f of readdirSync(sub).sort()) {
        if (/\.(glb|gltf)$/i.test(f)) list.push(path.join(sub, f));
      }
    }
  }
  return list;
}

const rows = [];
for (const src of process.argv.length > 2 ? process.argv.slice(2) : assets()) {
  const name = path.basename(src).replace(/\.(glb|gltf)$/i, "");
  const dst = path.join(out, `${name}.glb`);
  const t0 = Date.now();
  const run = spawnSync(bin, [src, dst, ...extra], { stdio: ["ignore", "ignore", "pipe"] });
  if (run.status !== 0) {
    const msg = String(run.stderr).trim().split("\n").pop();
    rows.push(`| ${name} | ${statSync(src).size} | — | — | not converted: ${msg.replace("gltf-sac: error: ", "")} |`);
    continue;
  }
  const secs = (Date.now() - t0) / 1000;
  let packed = "—";
  if (existsSync(pack)) {
    const p = path.join(packed_dir, `${name}.glb`);
    try {
      execFileSync(pack, ["-i", src, "-o", p, "-cc"], { stdio: "ignore" });
      packed = String(statSync(p).size);
    } catch {
      packed = "failed";
    }
  }
  // --bake auto may keep the asset in its source form: no stream to verify
  if (/source form, nothing baked/.test(String(run.stderr))) {
    rows.push(
      `| ${name} | ${statSync(src).size} | ${statSync(dst).size} | ${packed} | source form ` +
        `(--bake auto: smaller than baked), nothing baked; ${secs.toFixed(1)} s |`,
    );
    console.error(`done ${name}`);
    continue;
  }
  // the figures only: no threshold (verify's defaults fail e.g. MorphStressTest's STED)
  const lines = execFileSync(bin, ["verify", "--json", src, dst, "--max-kg", "inf", "--max-sted", "inf"])
    .toString()
    .trim()
    .split("\n");
  const r = lines.map((l) => JSON.parse(l));
  const worst = (k) => Math.max(...r.map((x) => x[k]));
  const frames = r.reduce((s, x) => s + x.frames, 0);
  const codec = r.reduce((s, x) => s + x.vertices, 0);
  const gltf = r.reduce((s, x) => s + x.gltf_vertices, 0);
  const streamBytes = r.reduce((s, x) => s + x.stream_bytes, 0);
  const bpvf = (streamBytes * 8) / r.reduce((s, x) => s + x.vertices * Math.max(1, x.frames - 1), 0);
  rows.push(
    `| ${name} | ${statSync(src).size} | ${statSync(dst).size} | ${packed} | ${r.length} streams, ` +
      `${frames} frames, ${codec}/${gltf} codec/glTF vertices; ${bpvf.toFixed(2)} bpvf, ` +
      `KG ≤ ${worst("kg").toFixed(3)} %, STED ≤ ${worst("sted").toFixed(4)}, ` +
      `max error ≤ ${worst("max_error").toFixed(4)}; ${secs.toFixed(1)} s |`,
  );
  console.error(`done ${name}`);
}
console.log("| asset | source bytes | gltf-sac bytes | gltfpack -cc bytes | round trip (worst stream) |");
console.log("|---|---|---|---|---|");
for (const r of rows) console.log(r);
