// Runs Khronos's glTF validator on exported files (used by tests/gltf_roundtrip.rs).
//
//   node validate.mjs FILE...
//
// Prints one JSON line per file: {file, errors, warnings, infos, hints, messages}, where
// messages lists every reported issue as "SEVERITY CODE at POINTER: MESSAGE". Exits 1
// when any file has an error or a warning (infos and hints, such as unused objects, are
// allowed), or when a file cannot be read or validated at all.

import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const SEVERITY = ["ERROR", "WARNING", "INFO", "HINT"];

/** Validates one file; external resources (.bin next to a .gltf) are read beside it. */
async function validateFile(file) {
  const bytes = new Uint8Array(await readFile(file));
  const dir = path.dirname(path.resolve(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.resolve(dir, decodeURIComponent(uri)))),
  });
  const issues = report.issues;
  return {
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages: issues.messages.map(
      (m) => `${SEVERITY[m.severity] ?? m.severity} ${m.code} at ${m.pointer ?? "/"}: ${m.message}`,
    ),
  };
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node validate.mjs FILE...");
  process.exit(2);
}
let failed = false;
for (const file of files) {
  try {
    const result = await validateFile(file);
    failed ||= result.errors > 0 || result.warnings > 0;
    console.log(JSON.stringify(result));
  } catch (error) {
    failed = true;
    console.log(JSON.stringify({ file, errors: 1, warnings: 0, infos: 0, hints: 0, messages: [`cannot validate: ${error}`] }));
  }
}
process.exit(failed ? 1 : 0);
