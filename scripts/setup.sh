#!/usr/bin/env bash
# Installs every build and run-time dependency of psa-ssl from Debian 12 packages.
# Idempotent: packages already present are skipped by apt. Run as root (or with sudo).
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libeigen3-dev            # linear algebra (MPL-2.0)
  libpcl-dev               # point-cloud I/O, KD-trees (BSD-3-Clause)
  libcgal-dev              # convex hull, min-area rectangle (GPL-3.0+ / LGPL-3.0+)
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev  # PNG views (Apache-2.0)
  libtorch-dev             # trainer (BSD-3-Clause)
  libopenblas0-openmp      # fast BLAS behind libtorch; reference BLAS is 15x slower
  libgloo-dev              # c10d Gloo headers for data-parallel training
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev             # command-line parsing (BSD-3-Clause)
  libyaml-cpp-dev          # configs, presets, sensor table (MIT)
  nlohmann-json3-dev       # JSON output (MIT)
  libxxhash-dev            # cache checksums (BSD-2-Clause)
  libtbb-dev               # parallel loops (Apache-2.0)
  libjemalloc2             # optional allocator for training runs
  python3-torch            # tests only: torch.load of psa-export's files (BSD-3-Clause)
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
