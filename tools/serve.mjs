// Tiny static file server for the web demo and the browser test (no dependencies).
//
//   node tools/serve.mjs [PORT]      # serves the repository root; the demo is at /web/
import { createServer } from 'node:http';
import { readFile, stat } from 'node:fs/promises';
import { extname, join, normalize, resolve, sep } from 'node:path';
import { fileURLToPath } from 'node:url';

const TYPES = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.json': 'application/json',
  '.wasm': 'application/wasm',
  '.glb': 'model/gltf-binary',
  '.gltf': 'model/gltf+json',
  '.bin': 'application/octet-stream',
  '.png': 'image/png',
};

export const ROOT = resolve(fileURLToPath(new URL('..', import.meta.url)));

/**
 * Serve `root` on 127.0.0.1:`port` (0: any free port), plus the files of `extra` (a Map from URL
 * path to a file anywhere, e.g. a test input outside the root); resolves to the http.Server.
 */
export function serve(root = ROOT, port = 0, extra = new Map()) {
  const server = createServer(async (req, res) => {
    try {
      const path = decodeURIComponent(new URL(req.url, 'http://x').pathname);
      let file = extra.get(path) ?? normalize(join(root, path));
      if (!extra.has(path) && file !== root && !file.startsWith(root + sep)) throw new Error('outside root');
      if ((await stat(file)).isDirectory()) file = join(file, 'index.html');
      const body = await readFile(file);
      res.writeHead(200, { 'content-type': TYPES[extname(file)] ?? 'application/octet-stream', 'cache-control': 'no-store' });
      res.end(body);
    } catch {
      res.writeHead(404, { 'content-type': 'text/plain' });
      res.end('not found');
    }
  });
  return new Promise((ok) => server.listen(port, '127.0.0.1', () => ok(server)));
}

if (process.argv[1] && resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const server = await serve(ROOT, Number(process.argv[2] ?? 8080));
  console.log(`serving ${ROOT} at http://127.0.0.1:${server.address().port}/web/`);
}
