#!/usr/bin/env bash
# Installs what building and testing EulerBush needs on a fresh Debian machine:
# a C toolchain and pkg-config, fontconfig/freetype headers and a font (plots), libclang
# (bindgen, for the FMI headers). Idempotent: installs only what is missing.
set -euo pipefail
pkgs=(build-essential pkg-config libfontconfig1-dev libfreetype-dev fonts-dejavu-core libclang-dev python3-venv)
missing=()
for p in "${pkgs[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi
command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }
