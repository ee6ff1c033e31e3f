// End-to-end browser test: Debian's chromium (headless, SwiftShader WebGL) driven by
// playwright-core loads web/index.html, which loads a converted GLB through GLTFLoader +
// SpectralAnimationPlugin; every frame is stepped through the AnimationMixer, rendered, and the
// geometry's vertex positions (and normals) are read back and compared with the native
// decoder's frames (≤ 1e-5 of the bounding-box diagonal). Saves a screenshot.
//
//   node tools/browser_test.mjs FILE.glb NATIVE.f32 [--screenshot OUT.png] [--frame K]
//   node tools/browser_test.mjs --bench FILE.glb [--json OUT.json]   # wasm ms/frame in Chromium
//   node tools/browser_test.mjs --first-frame FILE.glb [--warm 0|SMALL.glb] [--json OUT.json]
//   node tools/browser_test.mjs --plain FILE.glb [--screenshot OUT.png]   # a glTF without the extension plays as is
//   node tools/browser_test.mjs --compare SOURCE.glb OUTPUT.glb [--verify V.json] [--screenshot OUT.png]
//
// --bench: open time and ms/frame of the decoder in the page's thread and in its Web Worker.
// --first-frame: the demo page with the worker decoder plays FILE.glb; prints the time from
// "bytes available" (the page has the file's bytes, the worker and module already loaded and
// warmed up unless --warm 0) to
// the first animated frame on screen, the longest main-thread task the Long Tasks API saw from
// then to 2 s of playback, and the plugin's own longest main-thread stretch (everything else on
// the page is three.js, WebGL and the browser); --max-task MS makes that stretch a failure.
// --compare: the demo's comparison viewer (source and output side by side, error colours);
// checks that both play the same frame, that its KG and max error agree with `gltf-sac verify
// --json` (V.json) and saves a screenshot.
//
// The test serves the repository root (and FILE.glb wherever it is). NATIVE.f32 comes
// from `cargo run -p sac-decoder --example play_clip -- FILE.glb --dump NATIVE.f32`.
import { chromium } from 'playwright-core';
import { mkdtempSync, rmSync, existsSync } from 'node:fs';
import { readFile, writeFile } from 'node:fs/promises';
import { tmpdir } from 'node:os';
import { basename, join, relative, resolve } from 'node:path';
import { serve, ROOT } from './serve.mjs';
import { diagonal, maxAbsDiff } from './frame_compare.mjs';

const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
const argv = process.argv.slice(2);
const opt = (name) => {
  const i = argv.indexOf(name);
  if (i < 0) return undefined;
  const v = argv[i + 1];
  argv.splice(i, 2);
  return v;
};
const bench = opt('--bench');
const jsonOut = opt('--json');
const shot = opt('--screenshot');
const shotFrame = opt('--frame');
const firstFrame = opt('--first-frame');
const compare = opt('--compare');
const plain = opt('--plain');
const verifyJson = opt('--verify');
// Fail when the plugin holds the main thread longer than this (ms). Off by default: on a loaded
// shared machine wall-clock stretches include preemption, so CI only prints the figures.
const maxTask = opt('--max-task');

// Inputs outside the served repository root are served under /__input/.
const extra = new Map();
function urlPath(file) {
  const rel = relative(ROOT, resolve(file));
  if (!rel.startsWith('..')) return '/' + rel.split('\\').join('/');
  const url = `/__input/${extra.size}/${basename(file)}`;
  extra.set(url, resolve(file));
  return url;
}

if (!existsSync(CHROMIUM)) {
  console.error(`no chromium at ${CHROMIUM} (apt-get install -y chromium, or set CHROMIUM)`);
  process.exit(2);
}
const server = await serve(ROOT, 0, extra);
const base = `http://127.0.0.1:${server.address().port}`;
const profile = mkdtempSync(join(tmpdir(), 'sac-chromium-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: CHROMIUM,
  headless: true,
  viewport: { width: 800, height: 600 },
  args: [
    '--no-sandbox',
    '--use-angle=swiftshader',
    '--enable-unsafe-swiftshader',
    '--disable-background-networking',
    '--disable-component-update',
    '--disable-sync',
    '--no-first-run',
  ],
});
let failures = 0;
const fail = (m) => {
  console.error(`FAIL ${m}`);
  failures++;
};
try {
  const page = await context.newPage();
  const logs = [];
  page.on('console', (m) => logs.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => logs.push(`[pageerror] ${e.message}`));

  if (firstFrame) {
    const url = urlPath(firstFrame);
    const warm = opt('--warm');
    // --warm 0: a cold module; --warm FILE: warmed by that asset; default the module's warm-up.
    const w = warm === undefined ? '' : warm === '0' ? '&warm=0' : `&warm=${encodeURIComponent(urlPath(warm))}`;
    await page.goto(`${base}/web/index.html?file=${encodeURIComponent(url)}${w}`);
    await page.waitForFunction(() => (window.demoReady && window.demo.firstFrameMs !== null) || window.demoError, null, { timeout: 120000 });
    const err = await page.evaluate(() => window.demoError);
    if (err) throw new Error(`demo page failed: ${err}\n${logs.join('\n')}`);
    await page.waitForTimeout(2000); // 2 s of playback
    const r = await page.evaluate(async () => {
      const d = window.demo;
      const opened = await d.gltf.userData.spectralAnimation.asset.opened?.[0];
      const after = d.longTasks.filter((t) => t.start + t.duration >= d.tBytes);
      return {
        basis: d.info.basis,
        frames: d.info.frameCount,
        vertexCount: d.info.vertexCount,
        loadMs: d.loadMs,
        warmUpMs: d.warmUpMs ?? null,
        firstFrameMs: d.firstFrameMs,
        longestTaskMs: Math.max(0, ...after.map((t) => t.duration)),
        longTasks: after.map((t) => [Math.round(t.start - d.tBytes), Math.round(t.duration)]),
        workerOpenMs: opened?.ms ?? null,
        pluginLongestMs: d.mainThreadStats.longestMs,
        pluginSetupMs: d.mainThreadStats.setupMs,
        pluginFrameMs: d.mainThreadStats.frameMs,
        workerDecodeMsPerFrame: d.gltf.userData.spectralAnimation.clips[0].player.stats.decodeMs /
          Math.max(1, d.gltf.userData.spectralAnimation.clips[0].player.stats.frames),
      };
    });
    const out = { file: firstFrame, runtime: 'chromium-worker', ...r };
    console.log(JSON.stringify(out));
    if (jsonOut) await writeFile(jsonOut, JSON.stringify(out));
    if (maxTask !== undefined && !(r.pluginLongestMs < Number(maxTask))) {
      fail(`the plugin ran ${r.pluginLongestMs} ms at once on the main thread (> ${maxTask})`);
    }
  } else if (plain) {
    await page.goto(`${base}/web/index.html?file=${encodeURIComponent(urlPath(plain))}`);
    await page.waitForFunction(() => window.demoReady || window.demoError, null, { timeout: 120000 });
    const err = await page.evaluate(() => window.demoError);
    if (err) throw new Error(`demo page failed: ${err}\n${logs.join('\n')}`);
    await page.waitForTimeout(500);
    const r = await page.evaluate(() => ({ hud: document.getElementById('hud').textContent, t: window.demo.action?.time ?? null }));
    console.log(`${plain} in Chromium without the extension: "${r.hud}", clip time ${r.t}`);
    if (!(r.t > 0)) fail('the file\'s own animation does not play');
    if (shot) await page.screenshot({ path: shot });
  } else if (compare) {
    const [output] = argv;
    if (!output) throw new Error('usage: browser_test.mjs --compare SOURCE.glb OUTPUT.glb');
    let q = `file=${encodeURIComponent(urlPath(output))}&source=${encodeURIComponent(urlPath(compare))}&autoplay=0`;
    if (verifyJson) q += `&verify=${encodeURIComponent(urlPath(verifyJson))}`;
    await page.goto(`${base}/web/index.html?${q}`);
    await page.waitForFunction(() => window.demoReady || window.demoError, null, { timeout: 120000 });
    let err = await page.evaluate(() => window.demoError);
    if (err) throw new Error(`demo page failed: ${err}\n${logs.join('\n')}`);
    const fig = await page.evaluate(() => window.demo.figures);
    const info = await page.evaluate(() => window.demo.info);
    const k = shotFrame !== undefined ? Number(shotFrame) : Math.floor((info.frameCount - 1 + (info.firstFrame ?? 0)) / 2);
    await page.evaluate((f) => window.demo.setFrame(f), k);
    const frameError = await page.evaluate(() => window.demo.compare.frameError);
    console.log(
      `${output} against ${compare} in Chromium: ${fig.frames} frames, KG ${fig.kg.toFixed(3)} %, ` +
        `max error ${fig.maxError.toExponential(3)} × diagonal (viewer, glTF vertices)` +
        (fig.sted != null ? `, STED ${fig.sted.toFixed(4)} (verify)` : '') + `; frame ${k}: max error ${frameError.toExponential(3)}`,
    );
    if (process.env.SAC_DEBUG) console.log(fig.perFrame.map((e) => e.toExponential(1)).join(' '));
    if (!(fig.kg > 0 && fig.kg < 100)) fail(`KG ${fig.kg} is not a plausible error`);
    if (!(frameError <= fig.maxError * (1 + 1e-6))) fail(`frame ${k}'s error ${frameError} exceeds the clip's ${fig.maxError}`);
    if (verifyJson) {
      const v = JSON.parse((await readFile(verifyJson, 'utf8')).trim().split('\n')[0]);
      const rel = (a, b) => Math.abs(a - b) / Math.max(Math.abs(b), 1e-12);
      console.log(`  verify: KG ${v.kg.toFixed(3)} %, max error ${v.max_error.toExponential(3)}`);
      if (!(rel(fig.kg, v.kg) < 0.05)) fail(`viewer KG ${fig.kg} differs from verify's ${v.kg} by more than 5 %`);
      if (!(rel(fig.maxError, v.max_error) < 0.05)) fail(`viewer max error ${fig.maxError} differs from verify's ${v.max_error} by more than 5 %`);
    }
    if (shot) {
      await page.waitForTimeout(300);
      await page.screenshot({ path: shot });
      console.log(`  screenshot: ${shot}`);
    }
  } else if (bench) {
    // Decode time per frame of the wasm decoder in the page (positions only, as native).
    await page.goto(`${base}/web/blank.html`);
    const r = await page.evaluate(async (file) => {
      const { loadDecoder } = await import('/web/sac-decoder.js');
      const { benchDecode } = await import('/web/sac-bench.js');
      const { MeshoptDecoder } = await import('/node_modules/three/examples/jsm/libs/meshopt_decoder.module.js');
      const sac = await loadDecoder('/web/sac_decoder.wasm', { meshopt: MeshoptDecoder });
      const bytes = new Uint8Array(await (await fetch(file)).arrayBuffer());
      return benchDecode(sac, bytes);
    }, urlPath(bench));
    const out = { file: bench, runtime: 'chromium', ...r };
    console.log(JSON.stringify(out));
    // The same loop in the decoder's Web Worker.
    const w = await page.evaluate(async (file) => {
      const { loadWorkerDecoder } = await import('/web/sac-decoder.js');
      const meshopt = new URL('/node_modules/three/examples/jsm/libs/meshopt_decoder.module.js', location.href);
      const sac = await loadWorkerDecoder('/web/sac_decoder.wasm', { meshopt });
      const bytes = new Uint8Array(await (await fetch(file)).arrayBuffer());
      try {
        return await sac.bench(bytes);
      } finally {
        sac.terminate();
      }
    }, urlPath(bench));
    const outW = { file: bench, runtime: 'chromium-worker', ...w };
    console.log(JSON.stringify(outW));
    if (jsonOut) await writeFile(jsonOut, JSON.stringify(out));
  } else {
    const [file, nativePath] = argv;
    if (!file || !nativePath) throw new Error('usage: browser_test.mjs FILE.glb NATIVE.f32 [--screenshot OUT.png]');
    const native = new Float32Array((await readFile(nativePath)).buffer.slice(0));
    await page.goto(`${base}/web/index.html?autoplay=0&file=${encodeURIComponent(urlPath(file))}`);
    await page.waitForFunction(() => window.demoReady || window.demoError, null, { timeout: 120000 });
    const err = await page.evaluate(() => window.demoError);
    if (err) throw new Error(`demo page failed: ${err}\n${logs.join('\n')}`);
    const info = await page.evaluate(() => window.demo.info);
    const gl = await page.evaluate(() => {
      const g = window.demo.renderer.getContext();
      return `${g.getParameter(g.VERSION)}`;
    });
    const F = info.frameCount;
    const n = 3 * info.vertexCount;
    if (native.length !== 2 * F * n) throw new Error(`native dump has ${native.length} floats, expected ${2 * F * n}`);
    const diag = diagonal(native.subarray(0, n));
    let worstP = 0;
    let worstN = 0;
    let moved = 0;
    // Frames before firstFrame are reference poses the clip never plays.
    const first = info.firstFrame ?? 0;
    for (let i = first; i < F; i++) {
      const { positions, normals } = await page.evaluate((k) => window.demo.setFrame(k), i);
      worstP = Math.max(worstP, maxAbsDiff(positions, native.subarray(i * n, (i + 1) * n)) / diag);
      if (normals.length) worstN = Math.max(worstN, maxAbsDiff(normals, native.subarray((F + i) * n, (F + i + 1) * n)));
      moved = Math.max(moved, maxAbsDiff(positions, native.subarray(0, n)) / diag);
    }
    console.log(
      `${file} in Chromium (${gl}): ${F - first} frames × ${info.vertexCount} vertices through the plugin, ` +
        `max position error ${worstP.toExponential(2)} × diagonal, max normal error ${worstN.toExponential(2)}, ` +
        `largest motion ${moved.toFixed(3)} × diagonal`,
    );
    const plugin = await page.evaluate(() => window.demo.mainThreadStats.longestMs);
    console.log(`  the plugin's longest main-thread stretch: ${plugin.toFixed(1)} ms (worker decoder)`);
    if (maxTask !== undefined && !(plugin < Number(maxTask))) fail(`the plugin ran ${plugin} ms at once on the main thread (> ${maxTask})`);
    if (!(worstP <= 1e-5)) fail(`positions differ by ${worstP} of the diagonal (> 1e-5)`);
    if (!(worstN <= 1e-4)) fail(`normals differ by ${worstN} (> 1e-4)`);
    if (!(moved > 1e-3)) fail('the clip does not move the mesh: nothing was animated');
    // Something was drawn: the canvas is not all background.
    const k = shotFrame !== undefined ? Number(shotFrame) : Math.floor((F - 1 + first) / 2);
    await page.evaluate((f) => window.demo.setFrame(f), k);
    const lit = await page.evaluate(() => {
      const c = window.demo.renderer.domElement;
      const g = window.demo.renderer.getContext();
      const px = new Uint8Array(4 * c.width * c.height);
      g.readPixels(0, 0, c.width, c.height, g.RGBA, g.UNSIGNED_BYTE, px);
      let differ = 0;
      for (let i = 0; i < px.length; i += 4) {
        if (Math.abs(px[i] - 0x20) + Math.abs(px[i + 1] - 0x24) + Math.abs(px[i + 2] - 0x2b) > 24) differ++;
      }
      return differ / (c.width * c.height);
    });
    console.log(`  frame ${k}: ${(100 * lit).toFixed(1)} % of the canvas shows the mesh`);
    if (!(lit > 0.01)) fail(`the rendered frame is empty (${lit})`);
    if (shot) {
      await page.screenshot({ path: shot });
      console.log(`  screenshot: ${shot}`);
    }
  }
  if (failures) console.error(logs.join('\n'));
} finally {
  await context.close();
  server.close();
  rmSync(profile, { recursive: true, force: true });
}
if (failures) {
  console.error(`${failures} failure(s)`);
  process.exit(1);
}
