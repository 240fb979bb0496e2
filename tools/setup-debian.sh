#!/usr/bin/env bash
# Installs the Debian 12 packages that track2act's build, tests, fuzzers and examples need.
# Idempotent: when everything is already installed it changes nothing and exits at once.
# Usage (as root): bash tools/setup-debian.sh [--peers]
#   --peers  also installs the benchmark peers and Python tools (OpenCV, PyTorch, NumPy).
set -euo pipefail

packages=(
  build-essential cmake pkg-config git clang libclang-rt-14-dev clang-format
  libeigen3-dev libceres-dev libcgal-dev nlohmann-json3-dev libstb-dev libjpeg62-turbo-dev
  libgtest-dev googletest libbenchmark-dev libopenblas-dev
  libmujoco-dev libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
)
if [[ "${1:-}" == "--peers" ]]; then
  packages+=(libopencv-dev python3-torch python3-numpy)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [[ ${#missing[@]} -eq 0 ]]; then
  echo "setup-debian: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "setup-debian: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup-debian: done"
