#!/bin/sh
# Checks the system libraries that wheels cannot ship: EGL and Mesa's software GL driver for
# offscreen rendering. Installs them with apt-get when run as root on Debian/Ubuntu, else
# prints the one command that fixes it.
set -u
PKGS="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1"
missing=""
have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
have_lib 'libEGL.so.1' || missing="yes"
have_lib 'libGL.so.1' || missing="yes"
have_lib 'libEGL_mesa.so.0' || missing="yes"
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing system libraries for offscreen rendering: $PKGS"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $PKGS >/dev/null && exit 0
fi
echo "error: EGL/Mesa libraries for offscreen rendering are missing; fix with: sudo apt-get install -y $PKGS"
exit 1
