#!/usr/bin/env bash
# Installs what Tandem's build, demo and tests need on a fresh Debian machine with Rust:
# system packages (apt) and the Python packages used as independent oracles by the tests.
# Idempotent: a second run only checks. Runs as root (CI) or with sudo.
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '\033[1m[setup]\033[0m %s\n' "$*"; }

# --- system packages ---------------------------------------------------------
# xvfb and the X client libraries winit loads at run time: the mirror window's test (processes/xr/tests/mirror.rs)
# starts its own X server
apt_packages=(python3-pip mesa-vulkan-drivers libvulkan1 libopenxr-loader1
    xvfb libx11-6 libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0)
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
py_packages=(mcap scipy numpy roboticstoolbox-python rerun-sdk==0.36.3 jsonschema==4.26.0)
py_modules=(mcap scipy numpy roboticstoolbox rerun jsonschema)
need=()
for i in "${!py_modules[@]}"; do
    python3 -c "import ${py_modules[$i]}" 2>/dev/null || need+=("${py_packages[$i]}")
done
if [ "${#need[@]}" -gt 0 ]; then
    say "installing Python packages: ${need[*]}"
    python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore "${need[@]}"
fi

# --- MuJoCo 3.17.0 for the simulator (mujoco-rs links it dynamically) ---------
# The only source that works on these machines is the PyPI wheel; we take libmujoco out of it
# into .deps/mujoco/ (git-ignored). .cargo/config.toml points MUJOCO_DYNAMIC_LINK_DIR there
# and processes/sim/build.rs (and tools/build.rs) add it as an rpath.
mujoco_version=3.17.0
mujoco_dir=.deps/mujoco
if [ ! -f "$mujoco_dir/libmujoco.so.$mujoco_version" ] || [ ! -e "$mujoco_dir/libmujoco.so" ]; then
    say "fetching libmujoco $mujoco_version (PyPI wheel mujoco==$mujoco_version)"
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    python3 -m pip download --quiet --disable-pip-version-check --no-deps \
        "mujoco==$mujoco_version" -d "$tmp"
    mkdir -p "$mujoco_dir"
    python3 - "$tmp" "$mujoco_dir" "$mujoco_version" <<'PY'
import glob, os, sys, zipfile
tmp, out, ver = sys.argv[1:4]
wheels = glob.glob(os.path.join(tmp, "mujoco-*.whl"))
if not wheels:
    sys.exit("no mujoco wheel was downloaded")
name = f"mujoco/libmujoco.so.{ver}"
with zipfile.ZipFile(wheels[0]) as z:
    data = z.read(name)
dst = os.path.join(out, f"libmujoco.so.{ver}")
with open(dst + ".part", "wb") as f:
    f.write(data)
os.replace(dst + ".part", dst)
PY
    ln -sf "libmujoco.so.$mujoco_version" "$mujoco_dir/libmujoco.so"
    rm -rf "$tmp"
    trap - EXIT
fi
say "ready"
