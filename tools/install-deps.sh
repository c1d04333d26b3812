#!/usr/bin/env bash
# Installs the Debian 12 packages sawcal needs to build and run every check.
# Idempotent: packages already present are not fetched again. Run as root.
set -euo pipefail
packages=(
  g++ make cmake git python3 ca-certificates
  libeigen3-dev libceres-dev libexpected-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev librapidcheck-dev libbenchmark-dev
  lcov clang clang-tidy cppcheck libclang-rt-14-dev
  python3-matplotlib chromium
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
echo "install-deps: all ${#packages[@]} packages present"
