#!/usr/bin/env bash
# Debian packages the browser tests need (tests/viz: the live meshcat page and
# the recorded replays are opened in headless Chromium and checked from a
# screenshot; WebGL runs on the CPU through SwiftShader, shipped with chromium).
#
#   tools/browser-deps.sh            install what is missing (as root), else do nothing
#   tools/browser-deps.sh --check    only say what is missing (exit 1 if something is)
#
# Idempotent: when chromium is installed it changes nothing and does not touch
# the network; otherwise it runs `apt-get update` once and installs it.  The
# tests skip (saying why) when chromium is not there.
set -euo pipefail

required=(chromium)

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

missing=()
for p in "${required[@]}"; do installed "$p" || missing+=("$p"); done

if [ "${1:-}" = "--check" ]; then
    if [ ${#missing[@]} -eq 0 ]; then
        echo "browser-deps: all installed"
        exit 0
    fi
    echo "browser-deps: missing: ${missing[*]}"
    exit 1
fi

[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO=sudo
    else
        echo "browser-deps: need root to install: ${missing[*]}" >&2
        exit 1
    fi
else
    SUDO=
fi

export DEBIAN_FRONTEND=noninteractive
echo "browser-deps: installing ${missing[*]}" >&2
$SUDO apt-get update -qq >&2
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
