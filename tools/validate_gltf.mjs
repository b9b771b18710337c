// Validate glTF files with the Khronos glTF validator (npm gltf-validator, installed by
// tools/npm_deps.sh). Usage: node tools/validate_gltf.mjs FILE.glb ...
// Prints one JSON line per file: {"file", "errors", "warnings", "infos", "messages"}; exits 1
// if any file has an error.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
const require = createRequire(import.meta.url);
const validator = require("gltf-validator");
let failed = false;
for (const file of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
        maxIssues: 50,
    });
    const issues = report.issues;
    const messages = issues.messages
        .filter((m) => m.severity <= 1)
        .map((m) => `${m.code} ${m.pointer ?? ""}: ${m.message}`);
    console.log(JSON.stringify({
        file,
        errors: issues.numErrors,
        warnings: issues.numWarnings,
        infos: issues.numInfos,
        messages,
    }));
    if (issues.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
