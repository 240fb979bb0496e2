#!/usr/bin/env bash
# Installs the Debian 12 packages that track2act's build, tests, fuzzers and examples need.
# Idempotent: when everything is already installed it changes nothing and exits at once.
# Usage (as root): bash tools/setup-debian.sh [--python | --peers]
#   --python also installs what the Python tools and their tests need (PyTorch, NumPy): tools/run-tests.sh does.
#   --peers  that, and the benchmark peers (OpenCV).
set -euo pipefail

packages=(
  build-essential cmake pkg-config git clang libclang-rt-14-dev clang-format
  libeigen3-dev libceres-dev libcgal-dev nlohmann-json3-dev libstb-dev libjpeg62-turbo-dev libcli11-dev
  libgtest-dev googletest libbenchmark-dev libopenblas-dev
  libmujoco-dev libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
)
case "${1:-}" in
  --python) packages+=(python3-torch python3-numpy) ;;
  --peers) packages+=(python3-torch python3-numpy libopencv-dev) ;;
  "") ;;
  *) echo "setup-debian: unknown option '$1' (expected --python or --peers)" >&2; exit 2 ;;
esac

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
