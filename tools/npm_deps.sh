#!/bin/sh
# npm packages, installed together (npm prunes what a later --no-save install leaves out):
# - MicroPython's WebAssembly build runs the firmware tests (they skip without it);
# - three.js draws the browser twin of `talkinghead serve` (GET / says how to install it
#   when it is missing);
# - the Khronos glTF validator checks `export --gltf` files in the tests (they skip without it).
# Without Node.js both are skipped with a note, so a missing npm is not an error here.
set -u
MICROPYTHON="@micropython/micropython-webassembly-pyscript@1.27.0"
THREE="three@0.187.0"
VALIDATOR="gltf-validator@2.0.0-dev.3.10"
if ! command -v npm >/dev/null 2>&1 || ! command -v node >/dev/null 2>&1; then
    echo "note: Node.js/npm not found; MicroPython firmware tests, the serve page's three.js and the glTF validator test are skipped"
    exit 0
fi
[ -f node_modules/@micropython/micropython-webassembly-pyscript/micropython.mjs ] &&
    [ -f node_modules/three/build/three.module.js ] &&
    [ -f node_modules/gltf-validator/package.json ] && exit 0
npm install --silent --no-audit --no-fund --no-save "$MICROPYTHON" "$THREE" "$VALIDATOR" >/dev/null 2>&1 || \
    echo "note: could not install $MICROPYTHON, $THREE and $VALIDATOR from npm; the firmware tests, the serve page and the glTF validator test will say so"
exit 0
