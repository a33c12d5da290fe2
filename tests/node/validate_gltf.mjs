// Runs the Khronos glTF validator (npm gltf-validator) on each file given and prints its report
// (issue counts and every message) as one JSON object per file, one per line. Exit 0 always when
// the validator ran: the caller (tests/python/gltf) asserts on the counts.
//   node tests/node/validate_gltf.mjs cow.glb cow.gltf
import { readFileSync } from "node:fs";
import { basename } from "node:path";
import validator from "gltf-validator";

for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
    uri: basename(file),
    maxIssues: 1000,
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  console.log(
    JSON.stringify({ file, validatorVersion: report.validatorVersion, numErrors, numWarnings, numInfos, numHints, messages }),
  );
}
