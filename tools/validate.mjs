#!/usr/bin/env node
// Khronos glTF-Validator over .glb / .gltf files (or every such file under given folders).
//
//   node tools/validate.mjs [--quiet] <file-or-dir>...
//
// Exit status 1 if any file has an error or a warning, or cannot be read; 2 on bad usage.
// Infos and hints are printed but accepted: a SAC file always gets
//   UNSUPPORTED_EXTENSION (info)  – the validator does not know EXT_spectral_animation;
//   UNUSED_OBJECT (info)          – the stream bufferViews are referenced only by the extension.
// Any other info is printed too, so new ones get noticed in the CI log.

import { readFile, readdir, stat } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const SEVERITY = ["error", "warning", "info", "hint"];
const EXPECTED_INFOS = new Set(["UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"]);

async function collect(p, out) {
  const s = await stat(p);
  if (s.isDirectory()) {
    for (const e of (await readdir(p)).sort()) await collect(path.join(p, e), out);
  } else if (/\.(glb|gltf)$/i.test(p) || out.explicit.has(p)) {
    out.files.push(p);
  }
}

async function validateFile(file) {
  const data = new Uint8Array(await readFile(file));
  const dir = path.dirname(file);
  return validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0, // unlimited
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.join(dir, decodeURIComponent(uri)))),
  });
}

async function main() {
  const args = process.argv.slice(2);
  const quiet = args.includes("--quiet");
  const targets = args.filter((a) => a !== "--quiet");
  if (targets.length === 0) {
    console.error("usage: node tools/validate.mjs [--quiet] <file-or-dir>...");
    process.exit(2);
  }
  const acc = { files: [], explicit: new Set(targets) };
  for (const t of targets) await collect(t, acc);
  let failed = 0;
  const infoCodes = new Map();
  for (const file of acc.files) {
    let report;
    try {
      report = await validateFile(file);
    } catch (e) {
      console.log(`FAIL ${file}: cannot validate: ${e}`);
      failed++;
      continue;
    }
    const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
    const bad = numErrors + numWarnings > 0;
    if (bad) failed++;
    console.log(
      `${bad ? "FAIL" : "ok  "} ${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos, ${numHints} hints`,
    );
    for (const m of messages) {
      if (m.severity >= 2) infoCodes.set(m.code, (infoCodes.get(m.code) || 0) + 1);
      if (quiet && m.severity >= 2) continue;
      const note = m.severity >= 2 && !EXPECTED_INFOS.has(m.code) ? " (unexpected info)" : "";
      console.log(`     ${SEVERITY[m.severity] ?? m.severity} ${m.code} ${m.pointer ?? ""}: ${m.message}${note}`);
    }
  }
  if (infoCodes.size > 0) {
    const list = [...infoCodes].map(([c, n]) => `${c}×${n}`).join(", ");
    console.log(`infos/hints (accepted): ${list}`);
  }
  console.log(`${acc.files.length} files validated, ${failed} with errors or warnings`);
  process.exit(failed > 0 || acc.files.length === 0 ? 1 : 0);
}

main().catch((e) => {
  console.error(e);
  process.exit(1);
});
