#!/usr/bin/env bash
# Regenerates the screenshots in docs/images/ with the real Rerun viewer (headless, over
# lavapipe): `tandem replay` writes a recording at a moment of the gear-train session, and
# `rerun --headless --window-size 1280x800 --screenshot-to` renders it with its blueprint,
# without the viewer's start-up notices.
# Needs `bash tools/setup.sh` (rerun-sdk==0.36.3) and a built `tandem` (TANDEM=path to override).
set -euo pipefail
cd "$(dirname "$0")/.."
tandem="${TANDEM:-${CARGO_TARGET_DIR:-target}/debug/tandem}"
out=docs/images
mkdir -p "$out"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

shot() {
    local name="$1" journal="$2"
    shift 2
    "$tandem" replay "$journal" --rrd "$tmp/$name.rrd" "$@"
    # RUST_LOG=error: the viewer shows each of its own log messages (software rasterizer,
    # adapter, gRPC port, loading, headless size) as a notice over the top-right views; at
    # `error` it logs, and so shows, none of them
    RUST_LOG=error rerun --headless --window-size 1280x800 --screenshot-to "$tmp/$name.png" "$tmp/$name.rrd" >"$tmp/$name.log" 2>&1 \
        || { cat "$tmp/$name.log"; exit 1; }
    # The viewer renders at twice the window size; keep the committed images small.
    python3 - "$tmp/$name.png" "$out/$name.png" <<'PY'
import sys
try:
    from PIL import Image
except ImportError:
    import shutil; shutil.copy(sys.argv[1], sys.argv[2]); sys.exit(0)
im = Image.open(sys.argv[1])
im.resize((im.width // 2, im.height // 2), Image.LANCZOS).save(sys.argv[2], optimize=True)
PY
    echo "wrote $out/$name.png"
}

# 1. Two root groups: group 1 relative (orange), group 2 absolute (blue wireframe).
shot viz-1-two-styles tests/journals/gear-train.mcap --until 9 --no-plan
# 2. The scripted session: group 2 nested in group 1, the right controller inside group 1's
#    hull, so the nested hull is shown (the visibility rule).
shot viz-2-nested tests/journals/script-gear-train.mcap --until 6 --no-plan
# 3. The end of the session: exported, with the plan (order labels, arrows, the UR5's TCP
#    paths, green target poses) and its simulation (on `sim_time`; the view opens on `seq`).
shot viz-3-export tests/journals/gear-train.mcap
