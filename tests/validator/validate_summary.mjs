// Runs Khronos's glTF validator and prints a short summary per file (used by
// tests/export_onto.rs to compare an export with its original, whose own reports can be
// long: the Quaternius rat has 8008 errors).
//
//   node validate_summary.mjs FILE...
//
// One JSON line per file: {file, errors, warnings, serious}, where serious lists the
// distinct "SEVERITY CODE at POINTER" of its errors and warnings, sorted. Sets the exit
// code (without cutting stdout short) to 1 when a file cannot be validated.

import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const SEVERITY = ["ERROR", "WARNING", "INFO", "HINT"];

async function summarize(file) {
  const bytes = new Uint8Array(await readFile(file));
  const dir = path.dirname(path.resolve(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.resolve(dir, decodeURIComponent(uri)))),
  });
  const serious = new Set();
  for (const m of report.issues.messages) {
    if (m.severity <= 1) serious.add(`${SEVERITY[m.severity]} ${m.code} at ${m.pointer ?? "/"}`);
  }
  return {
    file,
    errors: report.issues.numErrors,
    warnings: report.issues.numWarnings,
    serious: [...serious].sort(),
  };
}

for (const file of process.argv.slice(2)) {
  try {
    console.log(JSON.stringify(await summarize(file)));
  } catch (error) {
    process.exitCode = 1;
    console.log(JSON.stringify({ file, error: `cannot validate: ${error}` }));
  }
}
