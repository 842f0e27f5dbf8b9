// Validate glTF 2.0 files with the Khronos glTF-Validator (npm "gltf-validator").
//
//   node tools/gltf_validate.mjs FILE.glb|FILE.gltf ...
//
// Prints one JSON line per file: {"path", "errors", "warnings", "infos", "hints",
// "messages": [{"code", "severity", "pointer", "message"}]} (severity 0 = error,
// 1 = warning, 2 = info, 3 = hint). Exit status 0 only when every file has 0 errors and
// 0 warnings; 1 otherwise; 2 on bad usage or an unreadable file. External resources of a
// .gltf (its .bin and images) are read relative to the file.
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (files.length === 0) {
  process.stderr.write("usage: node gltf_validate.mjs FILE.glb|FILE.gltf ...\n");
  process.exit(2);
}

let failed = false;
for (const file of files) {
  let data;
  try {
    data = new Uint8Array(await readFile(file));
  } catch (err) {
    process.stderr.write(`gltf_validate: cannot read ${file}: ${err.message}\n`);
    process.exit(2);
  }
  const dir = path.dirname(file);
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.join(dir, decodeURIComponent(uri)))),
  });
  const issues = report.issues;
  const out = {
    path: file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages: issues.messages.map((m) => ({
      code: m.code, severity: m.severity, pointer: m.pointer ?? null, message: m.message,
    })),
  };
  if (out.errors > 0 || out.warnings > 0) failed = true;
  process.stdout.write(JSON.stringify(out) + "\n");
}
process.exit(failed ? 1 : 0);
