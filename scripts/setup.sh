#!/usr/bin/env bash
# Installs everything gazedrake needs on Debian 12 / Python 3.11: graphviz's
# `dot` (for the block-diagram SVG; apt-get, as root, where it is missing)
# and the package with its test extras (drake, numpy, scipy, matplotlib,
# pydot, tqdm, pytest, hypothesis) from pyproject.toml.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v dot >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    (apt-get update -qq && apt-get install -y -qq graphviz >/dev/null) \
      || echo "setup: could not install graphviz; the SVG step will be skipped"
  else
    echo "setup: graphviz 'dot' is missing and cannot be installed here;" \
         "the SVG step will be skipped"
  fi
fi

python -m pip install -q --disable-pip-version-check -e '.[test]'
