#!/usr/bin/env bash
# Installs what Tandem's build, demo and tests need on a fresh Debian machine with Rust:
# system packages (apt), the Python packages used as independent oracles by the tests,
# libmujoco, and the Debian 13 root with Monado.
# Idempotent: a second run only checks. Runs as root (CI) or with sudo.
#
#   tools/setup.sh           everything
#   tools/setup.sh build     only what compiling needs (libmujoco, which the simulator links)
#   tools/setup.sh run       only what running the demo and the tests needs (the rest); network-
#                            and disk-bound, so tools/check.sh runs it beside the CPU-bound build
set -euo pipefail
cd "$(dirname "$0")/.."

say() { printf '\033[1m[setup]\033[0m %s\n' "$*"; }

# --- system packages ---------------------------------------------------------
# xvfb and the X client libraries winit loads at run time: the mirror window's test (processes/xr/tests/mirror.rs)
# starts its own X server; the Khronos core validation layer and hello_xr (libopenxr-utils), which
# the OpenXR tests run against our test runtime (docs/xr.md)
# qhull-bin: bare Qhull, bench-hull's peer (its version is checked below)
system_packages() {
    apt_packages=(python3-pip mesa-vulkan-drivers libvulkan1 libopenxr-loader1
        xvfb libx11-6 libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0
        openxr-layer-corevalidation libopenxr-utils qhull-bin)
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
    qhull_version="$(dpkg-query -W -f='${Version}' qhull-bin 2>/dev/null || true)"
    [ "$qhull_version" = "2020.2-5" ] || { echo "setup: qhull-bin is ${qhull_version:-missing}, not 2020.2-5 (Debian 12)" >&2; exit 1; }
}

# --- Python oracles for the tests and benchmark peers (never runtime dependencies) ---
# Each is pinned and checked by its installed version (importlib.metadata), not by import:
# an oracle of another version is reinstalled at the pinned one. The tests check the rerun
# CLI's own `rerun --version` before they use it (tests/rrd_stats.rs).
python_oracles() {
    py_pins=(
        mcap==1.6.0                     # tests/python_mcap.rs, tests/state_hash.rs
        blake3==1.0.8                   # tests/state_hash.rs (tests/python/state_hash.py)
        numpy==2.4.6
        scipy==1.17.1                   # the Robotics Toolbox's, and scipy users' Qhull
        roboticstoolbox-python==1.5.0   # the planner's kinematics oracle
        rerun-sdk==0.36.3               # the `rerun` CLI: rrd verify / rrd stats
        drake==1.51.1                   # bench-placement's peer (SNOPT)
        ortools==9.15.6755              # bench-placement's order peer (CP-SAT)
        jsonschema==4.26.0              # tools/study's Foxglove SceneUpdate check
        eclipse-zenoh==1.10.2           # processes/bridge: the ROS 2 JointTrajectory check (subscriber)
        rosbags==0.11.9                 # processes/bridge: its CDR deserializer and RIHS01 type hash
    )
    need=()
    for pin in "${py_pins[@]}"; do
        name="${pin%%==*}" want="${pin##*==}"
        have="$(python3 -c 'import sys; from importlib.metadata import version; print(version(sys.argv[1]))' "$name" 2>/dev/null || true)"
        [ "$have" = "$want" ] || need+=("$pin")
    done
    if [ "${#need[@]}" -gt 0 ]; then
        say "installing Python packages: ${need[*]}"
        # --no-compile: byte-compiling Drake's, SciPy's and the Toolbox's thousands of modules is
        # minutes of CPU beside the build; Python compiles what a test imports, when it does
        python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore --no-compile "${need[@]}"
    fi
    for pin in "${py_pins[@]}"; do
        name="${pin%%==*}" want="${pin##*==}"
        have="$(python3 -c 'import sys; from importlib.metadata import version; print(version(sys.argv[1]))' "$name" 2>/dev/null || true)"
        [ "$have" = "$want" ] || { echo "setup: $name is ${have:-missing}, not $want" >&2; exit 1; }
    done
    # awk reads all of it: with `head -n1` the CLI could still be writing its second line when
    # the pipe closed, and under pipefail the setup then failed at random (exit 102, silently)
    rerun_version="$(rerun --version 2>/dev/null | awk 'NR == 1 {print $2}')"
    [ "$rerun_version" = "0.36.3" ] || { echo "setup: \`rerun --version\` says ${rerun_version:-nothing}, not 0.36.3 (PATH?)" >&2; exit 1; }
}

# --- MuJoCo 3.17.0 for the simulator (mujoco-rs links it dynamically) ---------
# The only source that works on these machines is the PyPI wheel; we take libmujoco out of it
# into .deps/mujoco/ (git-ignored). .cargo/config.toml points MUJOCO_DYNAMIC_LINK_DIR there
# and processes/sim/build.rs (and tools/build.rs) add it as an rpath.
# The wheel is pinned by its hash (pip --require-hashes), and the library taken out of it by
# its own hash, checked on every run.
libmujoco() {
    mujoco_version=3.17.0
    mujoco_wheel_sha256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
    mujoco_lib_sha256=23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad
    mujoco_dir=.deps/mujoco
    if [ -f "$mujoco_dir/libmujoco.so.$mujoco_version" ] \
        && ! echo "$mujoco_lib_sha256  $mujoco_dir/libmujoco.so.$mujoco_version" | sha256sum --check --status; then
        say "$mujoco_dir/libmujoco.so.$mujoco_version is not the pinned build: fetching it again"
        rm -f "$mujoco_dir/libmujoco.so.$mujoco_version"
    fi
    if [ ! -f "$mujoco_dir/libmujoco.so.$mujoco_version" ] || [ ! -e "$mujoco_dir/libmujoco.so" ]; then
        say "fetching libmujoco $mujoco_version (PyPI wheel mujoco==$mujoco_version, sha256 $mujoco_wheel_sha256)"
        tmp="$(mktemp -d)"
        trap 'rm -rf "$tmp"' EXIT
        echo "mujoco==$mujoco_version --hash=sha256:$mujoco_wheel_sha256" > "$tmp/requirements.txt"
        python3 -m pip download --quiet --disable-pip-version-check --no-deps --require-hashes \
            --only-binary=:all: --python-version 3.11 --platform manylinux_2_28_x86_64 \
            -r "$tmp/requirements.txt" -d "$tmp"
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
        echo "$mujoco_lib_sha256  $mujoco_dir/libmujoco.so.$mujoco_version" | sha256sum --check --status \
            || { echo "setup: the libmujoco in the pinned wheel has another hash" >&2; exit 1; }
    fi
}

# --- Monado: a Debian 13 root for the tests against a real OpenXR runtime ---------
# Debian 12 has no Monado; tools/debian13-root.sh makes a Debian 13 root with monado-service 25
# once (debootstrap, ~3 min, ~1 GB, cached outside the clone) and later only checks it.
monado_root() {
    bash tools/debian13-root.sh ensure
}

case "${1:-all}" in
    all) system_packages; python_oracles; libmujoco; monado_root ;;
    build) python3 -m pip --version >/dev/null 2>&1 || system_packages; libmujoco ;;
    run) system_packages; python_oracles; monado_root ;;
    *) echo "usage: tools/setup.sh [build|run]" >&2; exit 2 ;;
esac
say "ready${1:+ ($1)}"
