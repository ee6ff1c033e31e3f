#!/usr/bin/env node
// gltf-sac output through glTF-Transform 4 with EXT_spectral_animation registered: the API
// (prune, dedup, texture resize / WebP) and the CLI through --config (copy, webp, resize,
// prune, dedup) keep every stream byte for byte, with its vertexMap, mesh, primitive and
// node; operations that change the baked vertices (weld, reorder, quantize, simplify) are
// refused with the stream named. Each kept output is then checked by the Khronos validator
// (tools/validate.mjs, 0 errors / 0 warnings) and played by the three.js plugin against the
// native frames of the *original* file (tools/three_plugin_test.mjs): unchanged frames.
//
//   node js/gltf-transform/test.mjs OUT_DIR FILE.glb NATIVE.f32 [FILE.glb NATIVE.f32 ...]
//
// NATIVE.f32: `target/debug/examples/play_clip FILE.glb --dump NATIVE.f32`.
import { execFileSync, spawnSync } from "node:child_process";
import { mkdirSync, readFileSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { NodeIO } from "@gltf-transform/core";
import { ALL_EXTENSIONS } from "@gltf-transform/extensions";
import { dedup, prune, quantize, reorder, textureCompress, weld } from "@gltf-transform/functions";
import { MeshoptDecoder, MeshoptEncoder } from "meshoptimizer";
import sharp from "sharp";
import { EXTSpectralAnimation, checkSpectralStreams } from "./index.mjs";

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, "../..");
const cli = path.join(repo, "node_modules/@gltf-transform/cli/bin/cli.js");
const config = path.join(here, "config.mjs");
const NAME = "EXT_spectral_animation";

const [outDir, ...pairs] = process.argv.slice(2);
if (!outDir || pairs.length === 0 || pairs.length % 2) {
  console.error("usage: node js/gltf-transform/test.mjs OUT_DIR FILE.glb NATIVE.f32 [...]");
  process.exit(2);
}
mkdirSync(outDir, { recursive: true });
let failures = 0;
const fail = (m) => {
  console.error(`FAIL ${m}`);
  failures++;
};

function glbJson(file) {
  const b = readFileSync(file);
  const n = b.readUInt32LE(12);
  return { json: JSON.parse(b.subarray(20, 20 + n).toString("utf8")), bin: b.subarray(28 + n) };
}

// The bytes of bufferView `v`, decoded when it is EXT_meshopt_compression data.
function viewBytes(json, bin, v) {
  const view = json.bufferViews[v];
  const ext = view.extensions?.EXT_meshopt_compression;
  if (!ext) return Buffer.from(bin.subarray(view.byteOffset ?? 0, (view.byteOffset ?? 0) + view.byteLength));
  const out = new Uint8Array(view.byteLength);
  const src = bin.subarray(ext.byteOffset ?? 0, (ext.byteOffset ?? 0) + ext.byteLength);
  MeshoptDecoder.decodeGltfBuffer(out, ext.count, ext.byteStride, src, ext.mode, ext.filter ?? "NONE");
  return Buffer.from(out);
}

// Each stream's identity: its bytes, vertexMap values and descriptor fields (indices may move).
function streams(file) {
  const { json, bin } = glbJson(file);
  return (json.extensions?.[NAME]?.streams ?? []).map((s) => {
    const v = json.bufferViews[s.bufferView];
    const bytes = Buffer.from(bin.subarray(v.byteOffset ?? 0, (v.byteOffset ?? 0) + v.byteLength));
    let map = null;
    if (s.vertexMap !== undefined) {
      const a = json.accessors[s.vertexMap];
      const size = a.componentType === 5125 ? 4 : 2;
      const view = viewBytes(json, bin, a.bufferView);
      const off = a.byteOffset ?? 0;
      map = [];
      for (let i = 0; i < a.count; i++) map.push(size === 4 ? view.readUInt32LE(off + 4 * i) : view.readUInt16LE(off + 2 * i));
    }
    const mesh = json.meshes[s.mesh];
    const node = s.node === undefined ? null : json.nodes[s.node];
    return {
      name: s.name,
      bytes: bytes.toString("base64"),
      map: map && map.join(","),
      mesh: mesh.name ?? null,
      nodeName: node ? node.name ?? null : null,
      nodeMesh: node ? node.mesh === s.mesh : null,
      positions: mesh.primitives[s.primitive].attributes.POSITION !== undefined,
      fields: JSON.stringify([s.frameCount, s.frameRate, s.vertexCount, s.basis, s.firstFrame, s.normals, s.extras]),
    };
  });
}

function sameStreams(a, b, what) {
  const x = streams(a);
  const y = streams(b);
  if (x.length === 0) return fail(`${a}: no stream`);
  if (JSON.stringify(x) !== JSON.stringify(y)) {
    return fail(`${what}: streams differ from ${a}: ${JSON.stringify(x.map((s) => s.name))} vs ${JSON.stringify(y.map((s) => s.name))}`);
  }
  console.log(`ok   ${what}: ${x.length} stream(s) kept byte for byte`);
}

await MeshoptEncoder.ready;
await MeshoptDecoder.ready;
// gltf-sac's output uses EXT_meshopt_compression (ALL_EXTENSIONS has glTF-Transform's)
const io = new NodeIO()
  .registerExtensions([...ALL_EXTENSIONS, EXTSpectralAnimation])
  .registerDependencies({ "meshopt.decoder": MeshoptDecoder, "meshopt.encoder": MeshoptEncoder });

const kept = []; // [file, native frames]
for (let i = 0; i < pairs.length; i += 2) {
  const [src, native] = [pairs[i], pairs[i + 1]];
  const base = path.join(outDir, path.basename(src, ".glb"));

  // API: a pipeline of operations that leave the baked vertices alone
  const doc = await io.read(src);
  await doc.transform(
    dedup(),
    prune(),
    textureCompress({ encoder: sharp, targetFormat: "webp", resize: [256, 256] }),
  );
  const apiOut = `${base}-api.glb`;
  await io.write(apiOut, doc);
  sameStreams(src, apiOut, `API dedup + prune + textureCompress(webp, 256²) ${path.basename(src)}`);
  kept.push([apiOut, native]);

  // CLI through --config: copy, webp, resize, prune, dedup in a chain
  let prev = src;
  for (const [cmd, ...args] of [["copy"], ["webp"], ["resize", "--width", "128", "--height", "128"], ["prune"], ["dedup"]]) {
    const out = `${base}-cli-${cmd}.glb`;
    const r = spawnSync("node", [cli, cmd, prev, out, ...args, "--config", config], { encoding: "utf8" });
    if (r.status !== 0) {
      fail(`gltf-transform ${cmd} ${prev}: exit ${r.status}\n${r.stderr}${r.stdout}`);
      break;
    }
    sameStreams(src, out, `CLI ${cmd} ${path.basename(src)}`);
    // the texture steps did their work where there are images
    const images = glbJson(out).json.images ?? [];
    if (cmd === "webp" && images.some((im) => im.mimeType !== "image/webp")) {
      fail(`gltf-transform webp ${prev}: images not WebP: ${JSON.stringify(images)}`);
    }
    prev = out;
  }
  kept.push([prev, native]);

  // operations that change the baked vertices: refused, naming the stream
  for (const [label, fn] of [
    ["weld", () => weld()],
    ["reorder", () => reorder({ encoder: MeshoptEncoder })],
    ["quantize", () => quantize()],
  ]) {
    const d = await io.read(src);
    await d.transform(fn());
    const problems = checkSpectralStreams(d);
    let message = "";
    try {
      await io.writeBinary(d);
    } catch (e) {
      message = String(e?.message ?? e);
    }
    if (problems.length === 0 && message === "") {
      // an operation that happened to leave these vertices as they were is fine
      console.log(`ok   API ${label} ${path.basename(src)}: vertices unchanged, streams kept`);
    } else if (!/EXT_spectral_animation stream \d+ \(".*"\): the vertices of mesh .* changed/.test(message) || !/before gltf-sac/.test(message)) {
      fail(`API ${label} ${src}: refused without a clear message: ${message}`);
    } else {
      console.log(`ok   API ${label} ${path.basename(src)}: refused (${message.split("\n")[0].slice(0, 110)}...)`);
    }
  }
  const r = spawnSync("node", [cli, "weld", src, `${base}-cli-weld.glb`, "--config", config], { encoding: "utf8" });
  if (r.status === 0 && !/EXT_spectral_animation/.test(r.stderr + r.stdout)) {
    // weld leaves gltf-sac's welded-by-vertexMap primitives alone only when nothing merges
    console.log(`ok   CLI weld ${path.basename(src)}: nothing merged`);
  } else if (!/the vertices of mesh .* changed/.test(r.stderr + r.stdout)) {
    fail(`CLI weld ${src}: exit ${r.status} without the reason\n${r.stderr}${r.stdout}`);
  } else {
    console.log(`ok   CLI weld ${path.basename(src)}: refused, exit ${r.status}`);
  }
}

// validator, then the plugin against the original's native frames
const run = (args) => {
  try {
    execFileSync("node", args, { cwd: repo, stdio: "inherit" });
  } catch {
    fail(`node ${args.join(" ")}`);
  }
};
run(["tools/validate.mjs", ...kept.map((k) => k[0])]);
// three.js cannot decode images in Node: the plugin plays a copy without textures (written
// through the extension too), the frames do not depend on them
const played = [];
for (const [file, native] of kept) {
  const d = await io.read(file);
  const textures = d.getRoot().listTextures();
  if (textures.length === 0) {
    played.push(file, native);
    continue;
  }
  for (const t of textures) t.dispose();
  const bare = file.replace(/\.glb$/, "-untextured.glb");
  await io.write(bare, d);
  sameStreams(file, bare, `untextured copy of ${path.basename(file)}`);
  played.push(bare, native);
}
run(["tools/three_plugin_test.mjs", ...played]);
if (failures) {
  console.error(`${failures} failure(s)`);
  process.exit(1);
}
console.log(`gltf-transform: ${pairs.length / 2} file(s), ${kept.length} outputs keep their streams and play the same frames`);
