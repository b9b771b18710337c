#!/bin/sh
# MediaPipe Face Mesh for `talkinghead capture` (face landmarks, offline: the 0.10.14 wheel
# bundles its models; the 1.x wheels bundle none and would download one at run time).
# Installed without its dependencies: its metadata asks for opencv-contrib-python, whose cv2
# would clash with the project's opencv-python-headless in one environment. The dependencies
# it really imports (absl-py, attrs, flatbuffers, protobuf<5, matplotlib) come with the
# project's `capture` extra; jax, jaxlib and sounddevice's audio input are not used by Face Mesh.
# Usage: sh tools/mediapipe.sh PATH/TO/pip
set -u
PIP=${1:-pip}
VERSION="0.10.14"
if "$PIP" show mediapipe 2>/dev/null | grep -q "^Version: $VERSION\$"; then
    exit 0
fi
"$PIP" install --quiet --no-deps "mediapipe==$VERSION" 2>&1 | grep -v "^WARNING: Location" ||
    true
"$PIP" show mediapipe 2>/dev/null | grep -q "^Version: $VERSION\$" ||
    echo "note: mediapipe==$VERSION did not install (its wheels are for CPython 3.12 and older); capture needs it, or use capture --templates"
exit 0
