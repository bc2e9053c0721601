// Runs the Khronos glTF-Validator on each file given and prints one JSON line per file
// (errors, warnings, infos, hints and the first messages). Exits 1 when any file has an
// error or a warning, 2 on bad usage.
//
// usage: node tests/gltf/validate.mjs FILE.glb|FILE.gltf ...
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node validate.mjs FILE.glb|FILE.gltf ...");
  process.exit(2);
}
let failed = false;
for (const file of files) {
  const bytes = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      readFile(path.join(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const i = report.issues;
  const bad = i.numErrors > 0 || i.numWarnings > 0;
  failed ||= bad;
  console.log(
    JSON.stringify({
      file,
      errors: i.numErrors,
      warnings: i.numWarnings,
      infos: i.numInfos,
      hints: i.numHints,
      messages: i.messages.slice(0, 12).map((m) => `${["error", "warning", "info", "hint"][m.severity]} ${m.code} ${m.pointer ?? ""}: ${m.message}`),
      validatorVersion: report.validatorVersion,
    }),
  );
}
process.exit(failed ? 1 : 0);
