// Khronos glTF-Validator on one file: prints its report's issues as JSON (used by tests/test_export.py).
const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");
const file = process.argv[2];
const data = new Uint8Array(fs.readFileSync(file));
validator.validateBytes(data, {
  uri: path.basename(file),
  maxIssues: 50,
  externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri} not expected`)),
}).then((report) => {
  console.log(JSON.stringify(report.issues));
}).catch((error) => {
  console.error(`validator failed: ${error}`);
  process.exit(1);
});
