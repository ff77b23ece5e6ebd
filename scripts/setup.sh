#!/usr/bin/env bash
# Set up (or reuse) the virtual environment .venv/ and the system libraries for
# offscreen rendering.  Safe to run again: it only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

# Offscreen OpenGL for mujoco.Renderer: EGL (default) and OSMesa (fallback).
if ! ldconfig -p 2>/dev/null | grep -q 'libOSMesa.so' || ! ldconfig -p 2>/dev/null | grep -q 'libEGL.so'; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    echo "setup: installing libosmesa6 libegl1 libgl1-mesa-dri (offscreen rendering)"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 libegl1 libgl1-mesa-dri >/dev/null
  else
    echo "setup: note: install libosmesa6 and libegl1 (Debian/Ubuntu) for videos; everything else works without them" >&2
  fi
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[dev]'
