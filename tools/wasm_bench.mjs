// Decode time of web/sac_decoder.wasm in Node (see web/sac-bench.js for what is measured).
//
//   node tools/wasm_bench.mjs FILE.glb [--json OUT.json]
import { readFile, writeFile } from 'node:fs/promises';
import { MeshoptDecoder } from 'three/examples/jsm/libs/meshopt_decoder.module.js';
import { loadDecoder } from '../web/sac-decoder.js';
import { benchDecode } from '../web/sac-bench.js';

const [file, flag, out] = process.argv.slice(2);
if (!file) {
  console.error('usage: wasm_bench.mjs FILE.glb [--json OUT.json]');
  process.exit(2);
}
const sac = await loadDecoder(undefined, { meshopt: MeshoptDecoder });
const r = { file, runtime: `node ${process.version}`, ...benchDecode(sac, new Uint8Array(await readFile(file))) };
console.log(JSON.stringify(r));
if (flag === '--json' && out) await writeFile(out, JSON.stringify(r));
