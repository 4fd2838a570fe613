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
# And, where it can be (as root, with apt-get), chromium: the browser tests
# (tests/test_browser.py) open a saved replay and a page of the manual in
# it, and are skipped, saying why, where it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBIAN_PACKAGES=(python3-venv graphviz libglib2.0-0 libegl1 libegl-mesa0
                 libgl1 libgl1-mesa-dri libx11-6)
BROWSER_PACKAGE=chromium
VENV=.venv

# The packages among "$@" that are not installed, one a line.
missing_packages() {
  command -v dpkg-query >/dev/null 2>&1 || return 0
  for package in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null \
        | grep -q "install ok installed"; then
      echo "$package"
    fi
  done
}

# Whether this shell can install Debian packages (root, with apt-get).
can_install() {
  [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1
}

mapfile -t missing < <(missing_packages "${DEBIAN_PACKAGES[@]}")
if [ ${#missing[@]} -gt 0 ]; then
  if can_install; then
    echo "setup: installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" \
      >/dev/null
  else
    echo "setup: missing Debian packages: ${missing[*]};" \
         "run as root: apt-get update && apt-get install ${missing[*]}" >&2
  fi
fi

if [ -n "$(missing_packages "$BROWSER_PACKAGE")" ] \
    && ! command -v "$BROWSER_PACKAGE" >/dev/null 2>&1; then
  if can_install; then
    echo "setup: installing $BROWSER_PACKAGE (for the browser tests)"
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
           apt-get install -y -qq "$BROWSER_PACKAGE" >/dev/null; }; then
      echo "setup: note: $BROWSER_PACKAGE could not be installed; the" \
           "browser tests will be skipped" >&2
    fi
  else
    echo "setup: note: $BROWSER_PACKAGE is not installed, so the browser" \
         "tests will be skipped; as root: apt-get update &&" \
         "apt-get install $BROWSER_PACKAGE" >&2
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
