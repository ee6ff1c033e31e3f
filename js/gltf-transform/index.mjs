// EXT_spectral_animation for glTF-Transform 4 (@gltf-transform/core): reads and writes the
// streams of gltf-sac's output (schema/README.md) so that glTF-Transform's API and CLI keep
// them through operations that leave the baked primitives' vertices alone (copy, texture
// compression and resizing, prune, dedup, ...).
//
// A stream codes its primitive's vertices in their order: POSITION (f32, in order) and the
// triangle indices define the codec mesh, and the decoder must derive the same base mesh and
// basis as the encoder. Operations that change either (weld, unweld, reorder, simplify, join,
// quantize, draco / meshopt compression, ...) cannot be followed by the stream, so writing a
// document whose baked primitive changed fails with an error naming the stream and what
// changed; run those operations before gltf-sac. `checkSpectralStreams(document)` reports the
// same problems without writing.

import { Extension, ExtensionProperty, PropertyType } from "@gltf-transform/core";

export const EXT_SPECTRAL_ANIMATION = "EXT_spectral_animation";
const NAME = EXT_SPECTRAL_ANIMATION;

/** 64-bit FNV-1a over 32-bit words, as a hex string (BigInt-free: two 32-bit halves). */
function hashWords(words, seed = 0) {
  let h1 = 0x811c9dc5 ^ seed;
  let h2 = 0x01000193 ^ seed;
  for (let i = 0; i < words.length; i++) {
    const w = words[i] >>> 0;
    h1 = Math.imul(h1 ^ w, 0x01000193) >>> 0;
    h2 = Math.imul(h2 ^ ((w << 7) | (w >>> 25)), 0x811c9dc5) >>> 0;
  }
  return h1.toString(16).padStart(8, "0") + h2.toString(16).padStart(8, "0");
}

/**
 * What a stream depends on in its primitive: POSITION's bits in order (f32), the triangle
 * indices as values (whatever their component type), and the mode. A string; equal strings
 * mean the stream still decodes on that primitive.
 */
export function primitiveFingerprint(prim) {
  const pos = prim.getAttribute("POSITION");
  if (!pos) return "no POSITION";
  const arr = pos.getArray();
  if (!(arr instanceof Float32Array) || pos.getNormalized() || pos.getType() !== "VEC3") {
    return `POSITION is ${pos.getType()} ${arr ? arr.constructor.name : "empty"}${pos.getNormalized() ? " normalized" : ""}, not f32 VEC3`;
  }
  const idx = prim.getIndices();
  const indices = idx ? Uint32Array.from(idx.getArray()) : new Uint32Array(0);
  const posWords = new Uint32Array(arr.buffer, arr.byteOffset, arr.length);
  return `mode ${prim.getMode()}, ${pos.getCount()} vertices ${hashWords(posWords)}, ${idx ? indices.length : "no"} indices ${hashWords(indices, 1)}`;
}

/** One stream of `EXT_spectral_animation`: its bytes and the properties it refers to. */
export class SpectralStream extends ExtensionProperty {
  static EXTENSION_NAME = NAME;

  init() {
    this.extensionName = NAME;
    this.propertyType = "SpectralStream";
    this.parentTypes = [];
  }

  getDefaults() {
    return Object.assign(super.getDefaults(), {
      primitive: null,
      node: null,
      vertexMap: null,
      data: null,
      frameCount: 1,
      frameRate: 30,
      vertexCount: 1,
      basis: "derived",
      firstFrame: null,
      normals: null,
      fingerprint: "",
    });
  }

  /** The stream bytes (the bufferView's content). */
  getData() { return this.get("data"); }
  setData(d) { return this.set("data", d); }
  /** The animated primitive (the stream's `mesh` is the mesh holding it). */
  getPrimitive() { return this.getRef("primitive"); }
  setPrimitive(p) { return this.setRef("primitive", p); }
  getNode() { return this.getRef("node"); }
  setNode(n) { return this.setRef("node", n); }
  getVertexMap() { return this.getRef("vertexMap"); }
  setVertexMap(a) { return this.setRef("vertexMap", a, { usage: "OTHER" }); }
  getField(k) { return this.get(k); }
  setField(k, v) { return this.set(k, v); }
}

/** Registers `EXT_spectral_animation` with a glTF-Transform Document or NodeIO. */
export class EXTSpectralAnimation extends Extension {
  static EXTENSION_NAME = NAME;
  extensionName = NAME;
  prewriteTypes = [PropertyType.BUFFER];

  createStream(name = "") {
    return new SpectralStream(this.document.getGraph(), name);
  }

  listStreams() {
    return Array.from(this.properties).filter((p) => p instanceof SpectralStream && !p.isDisposed());
  }

  /** @hidden */
  read(context) {
    const ext = context.jsonDoc.json.extensions?.[NAME];
    if (!ext) return this;
    const json = context.jsonDoc.json;
    // gltf-sac writes the static data with EXT_meshopt_compression but leaves raw what the SAC
    // decoder reads (each stream's POSITION, indices and vertexMap). glTF-Transform's writer
    // would code every accessor, those included, so its extension (its data decoded on read,
    // "meshopt.decoder" registered) is dropped here: documents with streams are written
    // uncompressed.
    const meshopt = this.document
      .getRoot()
      .listExtensionsUsed()
      .find((e) => e.extensionName === "EXT_meshopt_compression");
    if (meshopt && (ext.streams || []).length) meshopt.dispose();
    (ext.streams || []).forEach((def, i) => {
      const what = `${NAME} stream ${i} (${JSON.stringify(def.name ?? "")})`;
      const mesh = context.meshes[def.mesh];
      const prim = mesh?.listPrimitives()[def.primitive];
      const data = context.bufferViews[def.bufferView];
      if (!prim || !data) throw new Error(`${what}: mesh ${def.mesh} primitive ${def.primitive} or bufferView ${def.bufferView} does not exist`);
      const s = this.createStream(def.name ?? "");
      s.setPrimitive(prim);
      s.setData(data.slice());
      if (def.node !== undefined) s.setNode(context.nodes[def.node] ?? null);
      if (def.vertexMap !== undefined) {
        const vm = context.accessors[def.vertexMap];
        if (!vm) throw new Error(`${what}: vertexMap accessor ${def.vertexMap} does not exist`);
        s.setVertexMap(vm);
      }
      for (const k of ["frameCount", "frameRate", "vertexCount", "basis", "firstFrame", "normals"]) {
        if (def[k] !== undefined) s.setField(k, def[k]);
      }
      if (def.extras !== undefined) s.setExtras(def.extras);
      if (def.extensions !== undefined) s.setField("unknownExtensions", def.extensions);
      s.setField("fingerprint", primitiveFingerprint(prim));
      void json;
    });
    return this;
  }

  /** Problems that keep the streams from being written (empty: none). */
  check() {
    const problems = [];
    this.listStreams().forEach((s, i) => {
      const what = `${NAME} stream ${i} (${JSON.stringify(s.getName())})`;
      const prim = s.getPrimitive();
      if (!prim) {
        problems.push(`${what}: its primitive was removed (merged or disposed: join, dedup of meshes, ...)`);
        return;
      }
      const mesh = prim.listParents().find((p) => p.propertyType === PropertyType.MESH);
      if (!mesh) {
        problems.push(`${what}: its primitive is in no mesh`);
        return;
      }
      const now = primitiveFingerprint(prim);
      if (now !== s.getField("fingerprint")) {
        problems.push(
          `${what}: the vertices of mesh ${JSON.stringify(mesh.getName())} changed (was ${s.getField("fingerprint")}, now ${now}); ` +
            "the stream codes the original POSITION and indices in their order, so weld, reorder, simplify, join, quantize and " +
            "mesh compression must run before gltf-sac, not after",
        );
      }
      const node = s.getNode();
      if (node && node.getMesh() !== mesh) {
        problems.push(`${what}: its node ${JSON.stringify(node.getName())} no longer instantiates the stream's mesh`);
      }
      const vm = s.getVertexMap();
      if (vm && vm.getCount() !== prim.getAttribute("POSITION")?.getCount()) {
        problems.push(`${what}: vertexMap has ${vm.getCount()} entries for ${prim.getAttribute("POSITION")?.getCount()} vertices`);
      }
      if (s.getField("normals") === "morphTargets" && !prim.listTargets().some((t) => t.getAttribute("NORMAL"))) {
        problems.push(`${what}: normals "morphTargets" but the primitive lost its NORMAL morph targets`);
      }
    });
    return problems;
  }

  /** @hidden */
  prewrite(context, type) {
    if (type !== PropertyType.BUFFER) return this;
    const streams = this.listStreams();
    if (!streams.length) return this;
    const problems = this.check();
    if (problems.length) throw new Error(problems.join("\n"));
    const buffer = this.document.getRoot().listBuffers()[0];
    if (!buffer) throw new Error(`${NAME}: the document has no buffer for the stream bytes`);
    const list = context.otherBufferViews.get(buffer) || [];
    for (const s of streams) list.push(s.getData());
    context.otherBufferViews.set(buffer, list);
    return this;
  }

  /** @hidden */
  write(context) {
    const streams = this.listStreams();
    if (!streams.length) return this;
    const defs = streams.map((s) => {
      const prim = s.getPrimitive();
      const mesh = prim.listParents().find((p) => p.propertyType === PropertyType.MESH);
      const def = { name: s.getName() || undefined };
      def.mesh = context.meshIndexMap.get(mesh);
      def.primitive = mesh.listPrimitives().indexOf(prim);
      const node = s.getNode();
      if (node && context.nodeIndexMap.has(node)) def.node = context.nodeIndexMap.get(node);
      def.bufferView = context.otherBufferViewsIndexMap.get(s.getData());
      for (const k of ["frameCount", "frameRate", "vertexCount", "basis"]) def[k] = s.getField(k);
      const vm = s.getVertexMap();
      if (vm) def.vertexMap = context.accessorIndexMap.get(vm);
      for (const k of ["firstFrame", "normals"]) if (s.getField(k) !== null) def[k] = s.getField(k);
      const extras = s.getExtras();
      if (extras && Object.keys(extras).length) def.extras = extras;
      if (s.getField("unknownExtensions")) def.extensions = s.getField("unknownExtensions");
      if (def.mesh === undefined || def.bufferView === undefined || (vm && def.vertexMap === undefined)) {
        throw new Error(`${NAME} stream ${JSON.stringify(s.getName())}: its mesh, bytes or vertexMap was not written`);
      }
      return def;
    });
    const json = context.jsonDoc.json;
    json.extensions = json.extensions || {};
    json.extensions[NAME] = { streams: defs };
    return this;
  }
}

/** The problems `write` would refuse the document's streams for (empty: none). */
export function checkSpectralStreams(document) {
  const ext = document.getRoot().listExtensionsUsed().find((e) => e.extensionName === NAME);
  return ext ? ext.check() : [];
}
