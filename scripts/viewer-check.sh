#!/usr/bin/env bash
# The suite in a real viewer: Foxglove Studio 1.48 (web) in headless Chromium, live and from a bag.
#
#   scripts/viewer-check.sh [OUT_DIR]        (also: make viewer-check)
#
# 1. Installs what it needs on first use into .cache/viewer-check/ (gitignored):
#    @foxglove/studio-base 1.48.0 (its prebuilt web bundle assets/index.js), react and
#    react-dom 17.0.2 (UMD builds) and playwright-core, all with `npm pack` / `npm install`
#    from the npm registry; Debian's chromium with apt-get when /usr/bin/chromium is missing
#    (as root; otherwise it says what to install).
# 2. Starts `snake-bringup --foxglove PORT --mode free_running --record OUT_DIR/bag` (real-time
#    pacing, so the viewer sees the run as a user would), on a ROS domain of its own and
#    loopback only.
# 3. Connects @foxglove/ws-protocol 0.8.0's FoxgloveClient once offering only
#    foxglove.websocket.v1 and once only foxglove.sdk.v1 (scripts/viewer_check/ws_client.mjs):
#    each must negotiate its name and receive /joint_states, /tf and /scene.
#    Then runs scripts/viewer_check/check.mjs: imports docs/foxglove/snake-studio1.json through
#    Studio's own "Import layout", connects to the bridge, and at sim time 60 s checks that the
#    3D panel shows the robot and every plot panel has data; after the run it opens the bag
#    (Open local file, the MCAP data source) and checks the same panels.
# Screenshots and report.json go to OUT_DIR (default runs/viewer-check). Exit 0 when every
# check passed. Not part of `make test`; test/test_viewer_check.py runs it when npm and Chromium
# are there (SNAKE_VIEWER_CHECK=1).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$(realpath -m "${1:-$ROOT/runs/viewer-check}")"
CACHE="${VIEWER_CHECK_CACHE:-$ROOT/.cache/viewer-check}"
CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
PORT="${VIEWER_CHECK_PORT:-8799}"
SIM_TIME_S="${VIEWER_CHECK_SIM_TIME_S:-60}"
DURATION_S=$((SIM_TIME_S + 15))
STUDIO_VERSION=1.48.0
REACT_VERSION=17.0.2
PLAYWRIGHT_VERSION=1.66.0
WS_PROTOCOL_VERSION=0.8.0

need() { command -v "$1" >/dev/null || { echo "viewer-check: $1 is needed ($2)" >&2; exit 2; }; }
need node "Node.js 20 or newer"
need npm "npm, to fetch Studio's bundle"

# ---------------------------------------------------------------- first use: install
mkdir -p "$CACHE"
if [[ ! -f "$CACHE/studio/package/assets/index.js" ]]; then
    echo "viewer-check: fetching @foxglove/studio-base@$STUDIO_VERSION (36 MB) into $CACHE"
    (cd "$CACHE" && npm pack --silent "@foxglove/studio-base@$STUDIO_VERSION" >/dev/null)
    mkdir -p "$CACHE/studio" && tar xzf "$CACHE/foxglove-studio-base-$STUDIO_VERSION.tgz" -C "$CACHE/studio"
fi
if [[ ! -f "$CACHE/react/package/umd/react-dom.production.min.js" ]]; then
    (cd "$CACHE" && npm pack --silent "react@$REACT_VERSION" "react-dom@$REACT_VERSION" >/dev/null)
    mkdir -p "$CACHE/react"
    tar xzf "$CACHE/react-$REACT_VERSION.tgz" -C "$CACHE/react"
    tar xzf "$CACHE/react-dom-$REACT_VERSION.tgz" -C "$CACHE/react"
fi
if [[ ! -d "$CACHE/node_modules/playwright-core" || ! -d "$CACHE/node_modules/@foxglove/ws-protocol" ]]; then
    # playwright-core is the library only: it drives the system's Chromium (never
    # `playwright install`); @foxglove/ws-protocol is Foxglove's own protocol client
    npm install --silent --no-save --no-audit --no-fund --prefix "$CACHE" \
        "playwright-core@$PLAYWRIGHT_VERSION" "@foxglove/ws-protocol@$WS_PROTOCOL_VERSION"
fi
if [[ ! -x "$CHROMIUM" ]]; then
    if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
        apt-get install -y chromium >/dev/null
    else
        echo "viewer-check: $CHROMIUM is missing; install Debian's chromium (apt-get install chromium)" >&2
        exit 2
    fi
fi

# ---------------------------------------------------------------- the suite, live
cd "$ROOT"
make --no-print-directory venv >/dev/null
rm -rf "$OUT" && mkdir -p "$OUT"
export AMENT_PREFIX_PATH="$ROOT/.venv" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${VIEWER_CHECK_ROS_DOMAIN_ID:-87}"
.venv/bin/snake-bringup --foxglove "$PORT" --mode free_running --duration "$DURATION_S" \
    --record "$OUT/bag" >"$OUT/bringup.log" 2>&1 &
BRINGUP=$!
cleanup() { kill -INT "$BRINGUP" 2>/dev/null || true; wait "$BRINGUP" 2>/dev/null || true; }
trap cleanup EXIT
deadline=$((SECONDS + 90))
until grep -qs "listening on ws://127.0.0.1:$PORT" "$OUT/bag-logs/foxglove.log"; do
    if ! kill -0 "$BRINGUP" 2>/dev/null || ((SECONDS > deadline)); then
        echo "viewer-check: the bridge did not start (see $OUT/bringup.log)" >&2
        exit 1
    fi
    sleep 0.5
done

rc=0
# Foxglove's protocol client offering each subprotocol name, on the one port
for proto in foxglove.websocket.v1 foxglove.sdk.v1; do
    node --experimental-websocket --no-warnings scripts/viewer_check/ws_client.mjs "$CACHE" \
        "ws://127.0.0.1:$PORT" "$proto" 5 | tee -a "$OUT/ws-protocol.jsonl" || rc=1
done
node --experimental-websocket scripts/viewer_check/check.mjs --cache "$CACHE" \
    --chromium "$CHROMIUM" --layout docs/foxglove/snake-studio1.json --out "$OUT/live" \
    --ws "ws://127.0.0.1:$PORT" --sim-time-s "$SIM_TIME_S" || rc=1
wait "$BRINGUP" || rc=1
trap - EXIT

# ---------------------------------------------------------------- the bag
bag="$(ls "$OUT"/bag/*.mcap | head -1)"
node --experimental-websocket scripts/viewer_check/check.mjs --cache "$CACHE" \
    --chromium "$CHROMIUM" --layout docs/foxglove/snake-studio1.json --out "$OUT/bag-view" \
    --bag "$bag" || rc=1
echo "viewer-check: $([[ $rc -eq 0 ]] && echo passed || echo FAILED); screenshots in $OUT/live and $OUT/bag-view"
exit $rc
