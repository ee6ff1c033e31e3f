// Decode-time measurement of the wasm decoder, shared by Node (tools/wasm_bench.mjs) and the
// browser (tools/browser_test.mjs --bench) so both runtimes run the same loop.
//
// Returns { frames, vertexCount, basis, openSeconds, msPerFrame: [pass 1, pass 2, …] }:
// open = basis (derived: recomputed and checked; embedded: read) + solver factorization;
// each pass decodes every frame of clip 0 into one reused Float32Array (positions only) and
// reports the mean over frames 1…F−1. Pass 1 includes the engine's JIT tier-up of the module.
export function benchDecode(sac, glbBytes, passes = 3) {
  const asset = sac.openGLB(glbBytes);
  try {
    const info = asset.clips[0];
    let t = performance.now();
    asset.openClip(0);
    const openSeconds = (performance.now() - t) / 1e3;
    const positions = new Float32Array(3 * info.vertexCount);
    const msPerFrame = [];
    let frames = 0;
    for (let p = 0; p < passes; p++) {
      asset.frame(0, 0, { positions }); // rewind: frame 0 is the base mesh, no decode work
      frames = 1;
      t = performance.now();
      while (asset.next(0, { positions })) frames++;
      msPerFrame.push((performance.now() - t) / Math.max(frames - 1, 1));
    }
    return { frames, vertexCount: info.vertexCount, basis: info.basis, openSeconds, msPerFrame };
  } finally {
    asset.close();
  }
}
