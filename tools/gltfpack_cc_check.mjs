// Checks that gltfpack's -cc output holds the same geometry and animation as its output
// without compression, once three.js's MeshoptDecoder undoes EXT_meshopt_compression: the same
// vertices (each vertex's bytes over every attribute and morph target) and triangles up to
// gltfpack's vertex order (which differs between the two modes), the same bytes in every
// accessor that is not a vertex attribute or index, and the same nodes. Normals are not
// compared (see below).
// Used for the gltfpack baseline's rate (bench/src/gltfpack.rs): the rate is the -cc file,
// the distortion is measured on the plain one.
//
//     node tools/gltfpack_cc_check.mjs plain.glb cc.glb [more pairs...]
import { readFileSync } from 'node:fs';
import { MeshoptDecoder } from '../node_modules/three/examples/jsm/libs/meshopt_decoder.module.js';

function parseGlb(path) {
  const b = readFileSync(path);
  if (b.readUInt32LE(0) !== 0x46546c67) throw new Error(`${path}: not a GLB`);
  let off = 12, json = null, bin = null;
  while (off < b.length) {
    const len = b.readUInt32LE(off), type = b.readUInt32LE(off + 4);
    const data = b.subarray(off + 8, off + 8 + len);
    if (type === 0x4e4f534a) json = JSON.parse(data.toString('utf8'));
    else if (type === 0x004e4942) bin = data;
    off += 8 + len;
  }
  return { json, bin };
}

const COMPONENT = { 5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4 };
const TYPE = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4, MAT2: 4, MAT3: 9, MAT4: 16 };

// bytes of each buffer view, meshopt-decoded where compressed
async function views(glb) {
  await MeshoptDecoder.ready;
  return glb.json.bufferViews.map((v) => {
    const ext = v.extensions && v.extensions.EXT_meshopt_compression;
    if (!ext) return glb.bin.subarray(v.byteOffset || 0, (v.byteOffset || 0) + v.byteLength);
    if (ext.buffer !== 0) throw new Error('compressed data outside the GLB chunk');
    const src = glb.bin.subarray(ext.byteOffset || 0, (ext.byteOffset || 0) + ext.byteLength);
    const out = new Uint8Array(ext.count * ext.byteStride);
    MeshoptDecoder.decodeGltfBuffer(out, ext.count, ext.byteStride, src, ext.mode, ext.filter || 'NONE');
    return out;
  });
}

function accessorBytes(json, vs, i) {
  const a = json.accessors[i];
  const esize = COMPONENT[a.componentType] * TYPE[a.type];
  if (a.sparse) throw new Error(`accessor ${i} is sparse (not handled)`);
  if (a.bufferView === undefined) return new Uint8Array(0);
  const v = json.bufferViews[a.bufferView];
  const stride = v.byteStride || esize;
  const data = vs[a.bufferView];
  const out = new Uint8Array(a.count * esize);
  for (let e = 0; e < a.count; e++) {
    const s = (a.byteOffset || 0) + e * stride;
    out.set(data.subarray(s, s + esize), e * esize);
  }
  return out;
}

const args = process.argv.slice(2);
if (args.length < 2 || args.length % 2) {
  console.error('usage: node tools/gltfpack_cc_check.mjs plain.glb cc.glb [...]');
  process.exit(2);
}
let failed = false;
for (let p = 0; p < args.length; p += 2) {
  const a = parseGlb(args[p]), b = parseGlb(args[p + 1]);
  const va = await views(a), vb = await views(b);
  const problems = [];
  if (a.json.accessors.length !== b.json.accessors.length) problems.push('accessor counts differ');
  let bytes = 0;
  const perVertex = new Set();
  for (const g of [a, b]) {
    for (const m of g.json.meshes) for (const pr of m.primitives) {
      for (const i of Object.values(pr.attributes)) perVertex.add(i);
      for (const t of pr.targets || []) for (const i of Object.values(t)) perVertex.add(i);
      if (pr.indices !== undefined) perVertex.add(pr.indices);
    }
  }
  // positions only: -cc stores gltfpack's generated normals with the lossy octahedral filter,
  // and the benchmark measures positions
  const geometry = (g, vs) => g.json.meshes.flatMap((m) => m.primitives.map((pr) => {
    const ids = [pr.attributes.POSITION, ...(pr.targets || []).map((t) => t.POSITION)];
    const cols = ids.map((i) => [accessorBytes(g.json, vs, i), COMPONENT[g.json.accessors[i].componentType] * TYPE[g.json.accessors[i].type]]);
    const n = g.json.accessors[pr.attributes.POSITION].count;
    const keys = [];
    for (let v = 0; v < n; v++) keys.push(cols.map(([d, e]) => Buffer.from(d.subarray(v * e, v * e + e)).toString('hex')).join('|'));
    const idx = accessorBytes(g.json, vs, pr.indices);
    const ie = COMPONENT[g.json.accessors[pr.indices].componentType];
    const at = (j) => ie === 2 ? idx[2 * j] | (idx[2 * j + 1] << 8) : ie === 1 ? idx[j] : new DataView(idx.buffer, idx.byteOffset).getUint32(4 * j, true);
    const tris = [];
    for (let t = 0; t < idx.length / ie / 3; t++) {
      const k = [keys[at(3 * t)], keys[at(3 * t + 1)], keys[at(3 * t + 2)]];
      // the smallest of the three rotations (keeps the winding; meshopt may rotate triangles)
      tris.push([0, 1, 2].map((r) => [k[r], k[(r + 1) % 3], k[(r + 2) % 3]].join('/')).sort()[0]);
    }
    return { vertices: keys.sort(), triangles: tris.sort() };
  }));
  const ga = geometry(a, va), gb = geometry(b, vb);
  if (JSON.stringify(ga.map((g) => g.vertices)) !== JSON.stringify(gb.map((g) => g.vertices))) problems.push("vertices differ (beyond vertex order)");
  else if (JSON.stringify(ga) !== JSON.stringify(gb)) problems.push("triangles differ (beyond vertex order)");
  for (let i = 0; i < Math.min(a.json.accessors.length, b.json.accessors.length); i++) {
    if (perVertex.has(i)) continue;
    const x = a.json.accessors[i], y = b.json.accessors[i];
    for (const k of ['componentType', 'count', 'type', 'normalized', 'min', 'max']) {
      if (JSON.stringify(x[k]) !== JSON.stringify(y[k])) problems.push(`accessor ${i}: ${k} differs`);
    }
    const ba = accessorBytes(a.json, va, i), bb = accessorBytes(b.json, vb, i);
    bytes += ba.length;
    if (ba.length !== bb.length || ba.some((v, j) => v !== bb[j])) problems.push(`accessor ${i}: bytes differ`);
  }
  const nodes = (j) => JSON.stringify((j.nodes || []).map((n) => [n.mesh, n.translation, n.rotation, n.scale, n.matrix]));
  if (nodes(a.json) !== nodes(b.json)) problems.push('node transforms differ');
  const meshes = (j) => JSON.stringify(j.meshes);
  if (meshes(a.json) !== meshes(b.json)) problems.push('meshes differ');
  if (problems.length) {
    failed = true;
    console.log(`${args[p]} vs ${args[p + 1]}: DIFFERENT\n  ${problems.slice(0, 10).join('\n  ')}`);
  } else {
    console.log(`${args[p]} vs ${args[p + 1]}: identical positions (${ga.reduce((s, g) => s + g.vertices.length, 0)} vertices over all morph targets, up to vertex order), triangles and animation`);
  }
}
process.exit(failed ? 1 : 0);
