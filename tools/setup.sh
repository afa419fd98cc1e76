#!/usr/bin/env bash
# Installs what Tandem's build, demo and tests need on a fresh Debian machine with Rust:
# system packages (apt) and the Python packages used as independent oracles by the tests.
# Idempotent: a second run only checks. Runs as root (CI) or with sudo.
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '\033[1m[setup]\033[0m %s\n' "$*"; }

# --- system packages ---------------------------------------------------------
apt_packages=(python3-pip mesa-vulkan-drivers libvulkan1)
missing=()
for p in "${apt_packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    say "installing system packages: ${missing[*]}"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# --- Python oracles for the tests (never runtime dependencies) ---------------
py_packages=(mcap scipy numpy)
py_modules=(mcap scipy numpy)
need=()
for i in "${!py_modules[@]}"; do
    python3 -c "import ${py_modules[$i]}" 2>/dev/null || need+=("${py_packages[$i]}")
done
if [ "${#need[@]}" -gt 0 ]; then
    say "installing Python packages: ${need[*]}"
    python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore "${need[@]}"
fi
say "ready"
