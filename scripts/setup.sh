#!/usr/bin/env bash
# Sets gazedrake up on Debian 12 (Python 3.11), with only `python3` on the
# PATH: installs the Debian packages it needs where they are missing (with
# apt-get, as root), creates the project's virtual environment `.venv` and
# installs the package with its test and docs extras into it. Idempotent;
# when all is installed it only checks and returns in a few seconds.
#
# Debian packages:
# - python3-venv: `python3 -m venv` (Debian's system pip is externally
#   managed, PEP 668, so nothing goes into the system Python);
# - graphviz: `dot`, for the block-diagram SVG;
# - the runtime libraries of drake's wheel: libglib2.0-0 (linked by
#   libdrake.so, see `ldd`), and what VTK's headless rendering loads at run
#   time (libdrake.so names libEGL.so.1, libGL.so.1 and libX11.so.6):
#   libegl1, libgl1, libx11-6, and Mesa's EGL driver and software
#   rasterizer, libegl-mesa0 and libgl1-mesa-dri.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBIAN_PACKAGES=(python3-venv graphviz libglib2.0-0 libegl1 libegl-mesa0
                 libgl1 libgl1-mesa-dri libx11-6)
VENV=.venv

missing=()
if command -v dpkg-query >/dev/null 2>&1; then
  for package in "${DEBIAN_PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null \
        | grep -q "install ok installed"; then
      missing+=("$package")
    fi
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" \
      >/dev/null
  else
    echo "setup: missing Debian packages: ${missing[*]};" \
         "run as root: apt-get update && apt-get install ${missing[*]}" >&2
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
# Reinstall only when pyproject.toml changed since the last install.
stamp="$VENV/.gazedrake-installed"
if [ ! -f "$stamp" ] || ! cmp -s pyproject.toml "$stamp"; then
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
    -e '.[test,docs]'
  cp pyproject.toml "$stamp"
fi
