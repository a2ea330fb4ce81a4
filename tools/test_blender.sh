#!/usr/bin/env bash
# make test-blender: run tests_blender/ inside a real Blender program (Debian 13's 4.3.2) under Xvfb.
#
# The Debian 13 tree is built once with debootstrap into a cache folder outside the clone
# ($POINTAO_BLENDER_CACHE, default /var/cache/pointao-blender) and reused through a stamp file.
# Every mount made here is undone on exit, also on failure; the tree is never removed while
# something is mounted in it.
#
#   tools/test_blender.sh            build the tree if needed, then run the suite
#   tools/test_blender.sh --tree     only build the tree
#   tools/test_blender.sh --shell    a root shell in the tree (mounts made and undone)
#   tools/test_blender.sh --bench ARGS   run benchmarks/viewport.py in the tree's Blender
#   PYTEST_ARGS="-k frame" tools/test_blender.sh   extra pytest arguments
set -euo pipefail
cd "$(dirname "$0")/.."
SRC=$PWD

if [ "$(id -u)" != 0 ]; then
    echo "test-blender: skipped: needs root (debootstrap, chroot and bind mounts of /proc /dev /sys)"
    exit 0
fi

CACHE=${POINTAO_BLENDER_CACHE:-${XDG_CACHE_HOME:+$XDG_CACHE_HOME/pointao-blender}}
CACHE=${CACHE:-/var/cache/pointao-blender}
TREE=$CACHE/trixie
# What the tests need in the tree (Blender 4.3.2, its GPU through Mesa's EGL/GLX, Xvfb, xwd,
# ImageMagick, pytest for Blender's Python). A changed list is installed into the tree next time.
PACKAGES="blender python3-numpy python3-pytest xvfb xauth x11-apps imagemagick
    libgl1-mesa-dri libegl1 libegl-mesa0 libglx-mesa0"
PACKAGES=$(echo $PACKAGES)
TREE_STAMP=$TREE/.pointao-tree-v1
PACKAGES_STAMP=$TREE/.pointao-packages-$(echo "$PACKAGES" | md5sum | cut -c1-12)
mkdir -p "$CACHE"

MOUNTS=()
RUN_DIR=""

is_mounted() { # is anything mounted at or below $1?
    local target
    target=$(readlink -f "$1")
    awk -v t="$target" '$2 == t || index($2, t "/") == 1 { found = 1 } END { exit !found }' /proc/mounts
}

stop_xservers() { # any Xvfb left running in $1 (by the pid in its lock file)
    local lock pid
    for lock in "$1"/tmp/.X*-lock; do
        [ -e "$lock" ] || continue
        pid=$(tr -dc '0-9' <"$lock")
        if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
            kill "$pid" 2>/dev/null || true
            for _ in 1 2 3 4 5 6 7 8 9 10; do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
            kill -9 "$pid" 2>/dev/null || true
        fi
        rm -f "$lock"
    done
}

cleanup_mounts_now() { # unmount what this script mounted, in reverse order, retrying while
    # a process lets go of the tree; a mount still busy after 5 s is detached (lazy unmount)
    local m i
    for ((i = ${#MOUNTS[@]} - 1; i >= 0; i--)); do
        m=${MOUNTS[i]}
        for _ in $(seq 1 25); do
            is_mounted "$m" || break
            umount "$m" 2>/dev/null || sleep 0.2
        done
        if is_mounted "$m"; then
            umount -l "$m" 2>/dev/null
            echo "test-blender: $m was busy, lazily unmounted" >&2
        fi
    done
    MOUNTS=()
}

cleanup() {
    local rc=$? root
    set +e
    for root in "$TREE" "$TREE.partial"; do
        [ -d "$root" ] && stop_xservers "$root"
    done
    cleanup_mounts_now
    [ -n "$RUN_DIR" ] && ! is_mounted "$RUN_DIR" && rm -rf "$RUN_DIR"
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mount_binds() { # $1 = tree root
    local d
    for d in proc dev sys; do
        mkdir -p "$1/$d"
        # a bind left by a run that was killed is taken over (and unmounted at the end)
        is_mounted "$1/$d" || mount --bind "/$d" "$1/$d"
        MOUNTS+=("$1/$d")
    done
}

debian_mirror() { # the Debian mirror the host's apt sources name (not the security archive)
    local uri
    uri=$(cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null |
        awk '$1 == "deb" { for (i = 2; i <= NF; i++) if ($i ~ /^https?:\/\//) { print $i; break } }')
    uri+=$'\n'$(cat /etc/apt/sources.list.d/*.sources 2>/dev/null | awk '$1 == "URIs:" { print $2 }')
    uri=$(printf '%s\n' "$uri" | grep -E '^https?://' | grep -v -e security -e '-updates' |
        grep -E '/debian/?$' | head -n1)
    echo "${uri:-http://deb.debian.org/debian}"
}

build_tree() {
    [ -e "$TREE_STAMP" ] && return 0
    local mirror partial=$TREE.partial
    mirror=$(debian_mirror)
    echo "test-blender: building the Debian 13 tree in $TREE from $mirror (once; a few minutes)"
    command -v debootstrap >/dev/null || {
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
    }
    if [ -d "$partial" ]; then
        stop_xservers "$partial"
        if is_mounted "$partial"; then
            echo "test-blender: $partial has mounts (another run?); not removing it" >&2
            exit 1
        fi
        rm -rf "$partial"
    fi
    if [ -d "$TREE" ]; then # an old tree without the current stamp
        stop_xservers "$TREE"
        if is_mounted "$TREE"; then
            echo "test-blender: $TREE has mounts (another run?); not rebuilding it" >&2
            exit 1
        fi
        rm -rf "$TREE"
    fi
    debootstrap --variant=minbase trixie "$partial" "$mirror" >"$CACHE/debootstrap.log" 2>&1 || {
        tail -n 20 "$CACHE/debootstrap.log"
        exit 1
    }
    mv "$partial" "$TREE"
    touch "$TREE_STAMP"
}

install_packages() {
    [ -e "$PACKAGES_STAMP" ] && return 0
    echo "test-blender: installing into the tree: $PACKAGES"
    mount_binds "$TREE"
    chroot "$TREE" apt-get update -qq
    # shellcheck disable=SC2086
    chroot "$TREE" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
        --no-install-recommends $PACKAGES >"$CACHE/apt.log" 2>&1 || {
        tail -n 20 "$CACHE/apt.log"
        exit 1
    }
    chroot "$TREE" apt-get clean
    cleanup_mounts_now
    rm -f "$TREE"/.pointao-packages-*
    touch "$PACKAGES_STAMP"
    echo "test-blender: tree ready ($(du -sh "$TREE" | cut -f1))"
}


# One run at a time per cache (CI and a developer on the same machine).
exec 9>"$CACHE/lock"
flock 9

build_tree
install_packages
[ "${1:-}" = "--tree" ] && exit 0

# The zip first (it may set up .venv, minutes on a fresh clone), then the mounts.
[ "${1:-}" = "--shell" ] || make -s zip >/dev/null
ZIP=$(ls -t dist/pointao-*.zip 2>/dev/null | head -n1)

# A run folder inside the tree: the zip, the tests, the benchmarks, a fresh HOME.
RUN_DIR=$(mktemp -d "$TREE/tmp/pointao-run.XXXXXX")
RUN=/tmp/$(basename "$RUN_DIR")
mount_binds "$TREE"

if [ "${1:-}" = "--shell" ]; then
    chroot "$TREE" env HOME="$RUN" bash
    exit 0
fi

cp "$ZIP" "$RUN_DIR/pointao.zip"
cp -r tests_blender benchmarks "$RUN_DIR/"
mkdir -p "$RUN_DIR/home" "$RUN_DIR/out" "$RUN_DIR/tmp"

# Installing into the fresh HOME's user_default repository, with Blender's own command.
chroot "$TREE" env HOME="$RUN/home" blender -b --command extension install-file \
    -r user_default --enable "$RUN/pointao.zip" >"$RUN_DIR/install.log" 2>&1 || {
    cat "$RUN_DIR/install.log"
    exit 1
}

if [ "${1:-}" = "--bench" ]; then
    shift
    # laspy's autzen tile, when make test has fetched it (else the LIDaR demo at its size)
    cp tests/data/laspy/autzen_trim.laz "$RUN_DIR/" 2>/dev/null || true
    chroot "$TREE" env HOME="$RUN/home" TMPDIR="$RUN/tmp" POINTAO_RUN="$RUN" \
        python3 "$RUN/benchmarks/viewport.py" "$@"
    mkdir -p docs/benchmarks
    cp "$RUN_DIR"/out/viewport.md docs/benchmarks/viewport.md
    mkdir -p out && cp "$RUN_DIR"/out/viewport.json out/viewport.json
    exit 0
fi

# pytest runs inside Blender's own Python (background Blender); the tests start further
# Blender processes (blender -b -f/-a, and windows on Xvfb) themselves.
# shellcheck disable=SC2086
chroot "$TREE" env HOME="$RUN/home" TMPDIR="$RUN/tmp" POINTAO_RUN="$RUN" PYTHONDONTWRITEBYTECODE=1 \
    blender -b --python-exit-code 1 --python "$RUN/tests_blender/run.py" -- \
    -q -p no:cacheprovider ${PYTEST_ARGS:-} "$RUN/tests_blender"
