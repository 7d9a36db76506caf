#!/usr/bin/env bash
# Debian packages wbc needs beyond its Python wheels: the simulated world's
# depth camera (MuJoCo's offscreen renderer on the CPU, Mesa llvmpipe, through
# EGL (preferred) or OSMesa) and the C++ compiler that builds the native tick
# (wbc/native, against the venv's own pinocchio/proxsuite headers).
#
#   tools/system-deps.sh            install what is missing (as root), else do nothing
#   tools/system-deps.sh --check    only say what is missing (exit 1 if something is)
#
# Idempotent: when every package is installed it changes nothing and does not
# touch the network; otherwise it runs `apt-get update` once and installs the
# missing ones.  Called by ./dev's setup and by CI, as root.
set -euo pipefail

# EGL + GL dispatch (glvnd), Mesa's EGL vendor library and its software (DRI)
# driver: what mujoco.egl needs on a machine without a GPU.
required=(libegl1 libegl-mesa0 libgl1 libglx-mesa0 libopengl0 libgl1-mesa-dri)
# the native tick's compiler (./dev builds wbc/native with it)
command -v g++ >/dev/null 2>&1 || required+=(g++)
# OSMesa: the fallback backend (MUJOCO_GL=osmesa); installed when the release has it.
optional=(libosmesa6)

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

missing=()
for p in "${required[@]}"; do installed "$p" || missing+=("$p"); done
missing_opt=()
for p in "${optional[@]}"; do installed "$p" || missing_opt+=("$p"); done

if [ "${1:-}" = "--check" ]; then
    [ ${#missing[@]} -eq 0 ] && [ ${#missing_opt[@]} -eq 0 ] && { echo "system-deps: all installed"; exit 0; }
    [ ${#missing[@]} -gt 0 ] && echo "system-deps: missing (required): ${missing[*]}"
    [ ${#missing_opt[@]} -gt 0 ] && echo "system-deps: missing (optional): ${missing_opt[*]}"
    [ ${#missing[@]} -eq 0 ]
    exit $?
fi

if [ ${#missing[@]} -eq 0 ] && [ ${#missing_opt[@]} -eq 0 ]; then
    exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        SUDO=sudo
    else
        echo "system-deps: need root to install: ${missing[*]} ${missing_opt[*]}" >&2
        [ ${#missing[@]} -eq 0 ] && exit 0     # only optional ones missing: carry on
        exit 1
    fi
else
    SUDO=
fi

export DEBIAN_FRONTEND=noninteractive
echo "system-deps: installing ${missing[*]} ${missing_opt[*]}" >&2
$SUDO apt-get update -qq >&2
if [ ${#missing[@]} -gt 0 ]; then
    $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi
for p in "${missing_opt[@]}"; do
    if apt-cache show "$p" >/dev/null 2>&1; then
        $SUDO apt-get install -y -qq --no-install-recommends "$p" >&2 || \
            echo "system-deps: could not install optional $p (EGL still works)" >&2
    else
        echo "system-deps: optional $p is not in this release (EGL still works)" >&2
    fi
done
