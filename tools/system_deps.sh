#!/bin/sh
# Checks what wheels cannot ship: Python >= 3.11 with venv, and EGL plus Mesa's software GL
# driver for offscreen rendering (required); a DejaVu font for IPA labels, Xvfb for the
# live-window tests and Chromium for the browser-twin test (optional). Installs missing
# pieces with apt-get when run as root on Debian/Ubuntu; otherwise prints the one command
# that fixes it.
set -u
PYTHON=${PYTHON:-python3}
APT_UPDATED=""
as_root_apt() {
    [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1 || return 1
    echo "installing system packages: $*"
    if [ -z "$APT_UPDATED" ]; then
        DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null || return 1
        APT_UPDATED=yes
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

if ! command -v "$PYTHON" >/dev/null 2>&1 ||
    ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    echo "error: Python 3.11 or newer is needed; fix with: make PYTHON=/path/to/python3.11"
    exit 1
fi
if ! "$PYTHON" -c 'import venv, ensurepip' >/dev/null 2>&1; then
    ver=$("$PYTHON" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
    as_root_apt "python$ver-venv" ||
        { echo "error: Python's venv module is missing; fix with: sudo apt-get install -y python$ver-venv"; exit 1; }
fi

# Labels on contact sheets and videos need a font with IPA and Czech letters; without one
# they fall back to Pillow's font (IPA shows as boxes), so a missing font is only a note.
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
    as_root_apt fonts-dejavu-core ||
        echo "note: no DejaVu font; IPA labels will show as boxes. Fix with: sudo apt-get install -y fonts-dejavu-core"
fi

# The live-window tests run on Xvfb, an X server in memory; without it they skip.
if ! command -v Xvfb >/dev/null 2>&1; then
    as_root_apt xvfb ||
        echo "note: no Xvfb; the live-window tests will be skipped. Fix with: sudo apt-get install -y xvfb"
fi

# The browser twin of `talkinghead serve` is tested in headless Chromium; without it that
# test skips.
if ! command -v chromium >/dev/null 2>&1; then
    as_root_apt chromium ||
        echo "note: no Chromium; the browser-twin test will be skipped. Fix with: sudo apt-get install -y chromium"
fi

GL_PKGS="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1"
have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
if have_lib 'libEGL.so.1' && have_lib 'libGL.so.1' && have_lib 'libEGL_mesa.so.0'; then
    exit 0
fi
as_root_apt $GL_PKGS && exit 0
echo "error: EGL/Mesa libraries for offscreen rendering are missing; fix with: sudo apt-get install -y $GL_PKGS"
exit 1
