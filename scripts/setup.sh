#!/usr/bin/env bash
# Installs the Debian packages maskrl needs (only those missing), as root or through sudo: the
# build tools and libraries, every optional dependency the tests and examples use, and what
# those need that Debian only recommends (ocl-icd-opencl-dev: the OpenCL files oneDNN's CMake
# package requires; clang: the second compiler of the portability test and the fuzzers).
# scripts/check-setup.sh checks this list against what a build used.
set -euo pipefail
packages=(cmake ninja-build g++ libeigen3-dev doctest-dev catch2 libcli11-dev nlohmann-json3-dev
    libdnnl-dev ocl-icd-opencl-dev libopenmpi-dev openmpi-bin libopenblas-dev libode-dev
    gcc-arm-none-eabi libnewlib-arm-none-eabi clang)
# --list: print the packages, one a line, and install nothing (scripts/check-setup.sh reads them).
if [ "${1:-}" = "--list" ]; then
    printf '%s\n' "${packages[@]}"
    exit 0
fi
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo "installing: ${missing[*]}"
    $sudo apt-get update
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y --no-install-recommends "${missing[@]}"
fi
