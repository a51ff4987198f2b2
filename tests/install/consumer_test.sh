#!/usr/bin/env bash
# Installs the build tree into a temporary prefix, then configures and builds
# examples/consumer against it with find_package(GimbalCal), and checks the
# pkg-config files resolve. Usage: consumer_test.sh BUILD_DIR CONSUMER_SRC
set -euo pipefail
build=$1 src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
cmake -S "$src" -B "$tmp/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$tmp/prefix" >/dev/null
cmake --build "$tmp/consumer" >/dev/null
"$tmp/consumer/consumer"
libdir=$(ls -d "$tmp"/prefix/lib*/pkgconfig | head -1)
PKG_CONFIG_PATH=$libdir pkg-config --cflags --libs gimbalcal-gimbal | grep -q -- -lgimbalcal-gimbal
for f in calibration.txt calibration_short.txt; do
  [[ -f $tmp/prefix/share/gimbalcal/profiles/$f ]] || { echo "share/gimbalcal/profiles/$f not installed" >&2; exit 1; }
done
echo "consumer built and ran against the installed package"
