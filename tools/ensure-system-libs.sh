#!/bin/sh
# Headless rendering needs EGL and Mesa's software renderer (Debian package names).
packages="libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri"
missing=""
for p in $packages; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "installing system libraries for headless rendering:$missing"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null && exit 0
fi
echo "origami-anim: rendering needs these system packages, please install them:$missing" >&2
exit 0
