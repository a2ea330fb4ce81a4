#!/usr/bin/env bash
# Wheels the extension bundles (listed in blender_manifest.toml): laspy (pure Python),
# lazrs (LAZ decompression) and e57 (E57; no macOS x86_64 wheel exists) for Blender's
# Python 3.11 (4.2-5.0) and 3.13 (5.1+) on linux-x64, windows-x64, macos-x64 and
# macos-arm64. Idempotent; pinned versions.
set -euo pipefail
cd "$(dirname "$0")/.."
LASPY=2.7.0
LAZRS=0.8.2
E57=0.2.3
PIP="${PIP:-python3 -m pip}"
mkdir -p wheels
have() { compgen -G "wheels/$1" >/dev/null; }
have "laspy-$LASPY-py3-none-any.whl" || $PIP download -q --no-deps --only-binary=:all: -d wheels "laspy==$LASPY"
# fetch NAME VERSION PLATFORM...: the cp311 and cp313 wheels of NAME for each platform
fetch() {
  local name=$1 version=$2 py plat pat
  shift 2
  for py in 311 313; do
    for plat in "$@"; do
      case $plat in
        manylinux*) pat="$name-$version-cp$py-cp$py-manylinux*x86_64.whl" ;;
        *) pat="$name-$version-cp$py-cp$py-$plat.whl" ;;
      esac
      have "$pat" || $PIP download -q --no-deps --only-binary=:all: --python-version "$py" --platform "$plat" \
        -d wheels "$name==$version"
    done
  done
}
fetch lazrs "$LAZRS" manylinux2014_x86_64 win_amd64 macosx_10_12_x86_64 macosx_11_0_arm64
# E57 reading: the e57 package (Rust, about 0.4 MB a wheel); no macOS x86_64 wheel is published
fetch e57 "$E57" manylinux2014_x86_64 win_amd64 macosx_11_0_arm64
