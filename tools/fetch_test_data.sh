#!/usr/bin/env bash
# Real LAS/LAZ files from laspy's own test data (its source distribution on PyPI), for the
# reader tests. Idempotent; lands in tests/data/laspy (not committed).
set -euo pipefail
cd "$(dirname "$0")/.."
DEST=tests/data/laspy
FILES="simple.las simple.laz simple1_4.las extrabytes.las 1_4_w_evlr.laz plane.laz autzen_trim.laz"
ok=1
for f in $FILES; do [ -s "$DEST/$f" ] || ok=0; done
[ "$ok" = 1 ] && exit 0
PIP="${PIP:-python3 -m pip}"
tmp=$(mktemp -d)
$PIP download -q --no-deps --no-binary=:all: -d "$tmp" laspy==2.7.0
mkdir -p "$DEST"
for f in $FILES; do
  tar -xzf "$tmp"/laspy-2.7.0.tar.gz -C "$tmp" "laspy-2.7.0/tests/data/$f"
  cp "$tmp/laspy-2.7.0/tests/data/$f" "$DEST/$f"
done
rm -rf "$tmp"
