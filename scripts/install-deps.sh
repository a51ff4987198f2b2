#!/usr/bin/env bash
# Installs the Debian packages gimbal-imucal needs, only those missing.
# Idempotent: with everything present it does nothing and returns in well under a second.
# Usage: scripts/install-deps.sh [--test]   (--test adds what the test suite needs)
set -euo pipefail

pkgs=(cmake ninja-build g++ pkgconf
      libeigen3-dev libnlopt-cxx-dev libnlopt-dev nlohmann-json3-dev libfmt-dev libcli11-dev
      libusb-1.0-0-dev libudev-dev linux-libc-dev  # libudev: libusb's static link (pkg-config --static)
      libgtest-dev libgmock-dev libbenchmark-dev
      gnuplot-nox nettle-dev  # imucal-fit --report: figures (gnuplot) and SHA-256 of the inputs (nettle)
      python3 python3-dev pybind11-dev python3-pybind11 python3-numpy)  # the Python package gimbalcal
if [[ "${1:-}" == "--test" ]]; then
  # octave: loads the Matlab export in tests/imucal/matlab_octave_test.cpp (skipped without it).
  # clang-16 + libclang-rt-16-dev: the libFuzzer build (scripts/fuzz.sh); clang 14 cannot
  # compile libstdc++ 12's <expected>. tmux: drives terminal UIs in tests.
  # chromium: loads the report's index.html headless in tests/cli/report.sh (skipped without it).
  # python3-pytest: the Python package's tests (tests/python, ctest python.pytest).
  pkgs+=(python3-pytest octave clang-16 libclang-rt-16-dev tmux chromium)
fi

missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "install-deps: installing ${missing[*]}" >&2
sudo_cmd=()
[[ $(id -u) -ne 0 ]] && sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
