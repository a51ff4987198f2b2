#!/usr/bin/env bash
# Installs the build tree into a temporary prefix, then configures and builds
# examples/consumer against it with find_package(GimbalCal) and runs it. Then moves the
# installed tree elsewhere: the pkg-config files must name the moved paths (their
# prefix is ${pcfiledir}/..), and the consumer must build with pkg-config alone against
# the moved tree and run. For static and shared (BUILD_SHARED_LIBS=ON) builds alike.
# Usage: consumer_test.sh BUILD_DIR CONSUMER_SRC
set -euo pipefail
build=$1 src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
cmake -S "$src" -B "$tmp/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$tmp/prefix" >/dev/null
cmake --build "$tmp/consumer" >"$tmp/build.log" 2>&1 || { cat "$tmp/build.log" >&2; exit 1; }
"$tmp/consumer/consumer"
for f in calibration.txt calibration_short.txt; do
  [[ -f $tmp/prefix/share/gimbalcal/profiles/$f ]] || { echo "share/gimbalcal/profiles/$f not installed" >&2; exit 1; }
done

# The same tree at another place: nothing in it may still point at the first one.
mv "$tmp/prefix" "$tmp/moved"
pc=$(find "$tmp/moved" -name gimbalcal-imucal.pc -printf '%h\n')
[[ -n $pc ]] || { echo "gimbalcal-imucal.pc not installed" >&2; exit 1; }
libdir=$(realpath "$pc/..")
static=()
[[ -f $libdir/libgimbalcal-imucal.a ]] && static=(--static)
flags=$(PKG_CONFIG_PATH=$pc pkg-config "${static[@]}" --cflags --libs gimbalcal-gimbal gimbalcal-imucal)
[[ $flags == *-lgimbalcal-gimbal* && $flags == *-lgimbalcal-imucal* ]] || { echo "pkg-config: no -l of ours in: $flags" >&2; exit 1; }
inc=0 lib=0
for w in $flags; do
  case $w in -I* | -L*) ;; *) continue ;; esac
  dir=$(realpath -m "${w:2}")
  if [[ $dir == "$tmp"/* && $dir != "$tmp"/moved/* ]]; then
    echo "pkg-config names the tree before the move: $w" >&2; exit 1
  fi
  [[ $w == -I* && $dir == "$tmp/moved/include" ]] && inc=1
  [[ $w == -L* && $dir == "$libdir" ]] && lib=1
done
[[ $inc -eq 1 && $lib -eq 1 ]] || { echo "pkg-config does not name the moved include and lib folders: $flags" >&2; exit 1; }
# Debian's libusb-1.0.pc lists -ludev for its own static archive; the link takes libusb's
# shared object, so without libudev-dev that word is left out rather than failing here.
if [[ ${#static[@]} -gt 0 && $("${CXX:-c++}" -print-file-name=libudev.so) == libudev.so ]]; then
  flags=${flags//-ludev/}
fi
# shellcheck disable=SC2086  # the flags are words
"${CXX:-c++}" -std=c++23 "$src/main.cpp" $flags -Wl,-rpath,"$libdir" -o "$tmp/consumer_pc"
"$tmp/consumer_pc" >/dev/null
echo "consumer built and ran against the installed package, and with pkg-config against the moved one"
