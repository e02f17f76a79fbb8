#!/usr/bin/env bash
# Installs TriaxDEM's build dependencies from Debian 12's archive, idempotently:
# does nothing when every package is present; runs `apt-get update` first only when it must install.
set -euo pipefail
pkgs=(build-essential cmake libeigen3-dev libtbb-dev libxsimd-dev libbenchmark-dev catch2
      libtomlplusplus-dev libcli11-dev python3-matplotlib clang-format)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
