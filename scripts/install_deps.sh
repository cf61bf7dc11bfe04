#!/usr/bin/env bash
# Installs the Debian packages springbench needs that are missing (Debian 12). Called by the
# README's two commands; safe to run again: it only asks apt-get for what is not installed.
set -euo pipefail
packages=(
  cmake ninja-build g++ git pkg-config ccache
  libhdf5-dev hdf5-tools nlohmann-json3-dev
  libglew-dev libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libstb-dev libvulkan-dev mesa-vulkan-drivers
  libbenchmark-dev libgtest-dev clang-format
  python3 python3-numpy python3-h5py python3-matplotlib
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "springbench: installing missing packages: ${missing[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "springbench: not root and no sudo: install ${missing[*]} yourself" >&2; exit 1; }
  sudo=sudo
fi
export DEBIAN_FRONTEND=noninteractive
# A fresh machine may have empty package lists: update once, then install.
$sudo apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null 2>&1 || {
  $sudo apt-get update -q >/dev/null
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
}
