#!/bin/sh
# The firmware tests run the firmware under MicroPython's WebAssembly build from npm.
# Without Node.js those tests skip with a reason, so a missing npm is not an error here.
set -u
PKG="@micropython/micropython-webassembly-pyscript@1.27.0"
if ! command -v npm >/dev/null 2>&1 || ! command -v node >/dev/null 2>&1; then
    echo "note: Node.js/npm not found; MicroPython firmware tests will be skipped"
    exit 0
fi
[ -f node_modules/@micropython/micropython-webassembly-pyscript/micropython.mjs ] && exit 0
npm install --silent --no-audit --no-fund --no-save "$PKG" >/dev/null 2>&1 || \
    echo "note: could not install $PKG from npm; MicroPython firmware tests will be skipped"
exit 0
