#!/usr/bin/env bash
# Install what rankrl needs on a fresh Debian/Ubuntu machine with Python >= 3.11.
#   bash scripts/setup.sh         the package and its runtime dependencies
#   bash scripts/setup.sh --dev   also the test and benchmark dependencies (pytest, Ray, SB3, choix, Selenium)
#                                 and Debian's headless browser for the labelling page's tests
set -euo pipefail
cd "$(dirname "$0")/.."

extras=""
[ "${1:-}" = "--dev" ] && extras="[dev]"

# Offscreen MuJoCo rendering on the CPU (Mesa llvmpipe through EGL).
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
  if [ -n "$extras" ]; then
    # The human teacher's page is tested in a real browser: Chromium and its driver, offline (no downloads).
    $SUDO apt-get install -y -qq --no-install-recommends chromium chromium-driver >/dev/null
  fi
fi

PY=${PYTHON:-python3}
# The pinned CPU build of torch first: an unpinned torch would pull a multi-GB CUDA build.
"$PY" -m pip install -q --disable-pip-version-check "torch==2.13.0"
"$PY" -m pip install -q --disable-pip-version-check -e ".${extras}"
