#!/usr/bin/env bash
# Mesa's EGL/OpenGL libraries, which the bpy wheel needs for its GPU module without a GPU.
# Installs them on Debian/Ubuntu as root; otherwise prints the exact command and fails.
set -euo pipefail
PKGS="libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libglx-mesa0 libxi6 libxxf86vm1 libxfixes3 libxrender1 libxkbcommon0 libsm6"
have() { ldconfig -p 2>/dev/null | grep -q "$1"; }
dri_ok() { compgen -G "/usr/lib/*/dri/swrast_dri.so" >/dev/null || [ -e /usr/lib/dri/swrast_dri.so ]; }
missing=0
for lib in libEGL.so.1 libGL.so.1 libEGL_mesa.so.0 libXi.so.6 libXxf86vm.so.1 libXfixes.so.3 libXrender.so.1 libxkbcommon.so.0 libSM.so.6; do
  have "$lib" || { echo "missing: $lib"; missing=1; }
done
dri_ok || { echo "missing: Mesa swrast DRI driver"; missing=1; }
[ "$missing" = 0 ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # shellcheck disable=SC2086
  apt-get install -y -qq --no-install-recommends $PKGS >/dev/null
  echo "installed: $PKGS"
  exit 0
fi
echo "Mesa EGL/OpenGL libraries are missing. Install them, then run make again:"
echo "  sudo apt-get install -y $PKGS"
exit 1
