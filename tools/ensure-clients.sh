#!/bin/sh
# Installs the real clients the export tests hand files to: Blender and Chromium (Debian), numpy
# 1.23.5 for Blender's Python (Debian's Blender 3.4 glTF importer uses np.bool, gone in numpy 1.24),
# and the npm packages in tools/clients (glTF-Validator, FOLD, three.js, playwright-core).
# Idempotent and quick when everything is there; says what it could not install and why.
# The tests skip, naming the reason, whatever is still missing.
cd "$(dirname "$0")/clients" || exit 0
missing_report=""
note() { missing_report="$missing_report
  $1"; }

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

apt_missing=""
for p in blender chromium; do installed "$p" || apt_missing="$apt_missing $p"; done
if [ -n "$apt_missing" ]; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    echo "ensure-clients: apt-get install$apt_missing"
    apt-get update -qq >/dev/null 2>&1
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $apt_missing \
      >/dev/null 2>apt.log || note "apt:$apt_missing: apt-get install failed (tools/clients/apt.log)"
  else
    note "apt:$apt_missing: needs apt-get as root"
  fi
fi

if command -v blender >/dev/null 2>&1 && [ ! -f blender-numpy/numpy/__init__.py ]; then
  pip=""
  for candidate in ../../.venv/bin/pip pip3; do  # any pip: the wheel is picked for Blender's Python 3.11
    command -v "$candidate" >/dev/null 2>&1 && { pip="$candidate"; break; }
  done
  [ -z "$pip" ] && python3 -m pip --version >/dev/null 2>&1 && pip="python3 -m pip"
  if [ -z "$pip" ]; then
    note "numpy 1.23.5 for Blender: no pip found"
  else
    echo "ensure-clients: numpy 1.23.5 for Blender's Python into tools/clients/blender-numpy"
    $pip install -q --target blender-numpy --only-binary=:all: --python-version 3.11 \
      --platform manylinux2014_x86_64 numpy==1.23.5 >/dev/null 2>pip.log \
      || note "numpy 1.23.5 for Blender: pip failed (tools/clients/pip.log)"
  fi
fi

if ! command -v npm >/dev/null 2>&1; then
  note "npm packages (gltf-validator, fold, three, playwright-core): npm is not installed"
elif [ ! -d node_modules/gltf-validator ] || [ ! -d node_modules/fold ] \
  || [ ! -d node_modules/three ] || [ ! -d node_modules/playwright-core ]; then
  echo "ensure-clients: npm install in tools/clients"
  npm install --no-audit --no-fund --silent >/dev/null 2>npm.log \
    || note "npm packages: npm install failed (tools/clients/npm.log)"
fi

[ -n "$missing_report" ] && echo "ensure-clients: not installed (the tests that need them skip):$missing_report" >&2
exit 0
