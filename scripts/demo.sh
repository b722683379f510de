#!/usr/bin/env bash
# The main job on built-in defaults (run by `make demo` inside the venv's environment):
# manipulability maps, the paper's Section 4 experiment, and the ROS 2 suite in lockstep.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bin=.venv/bin
out=runs

echo "== 1/3 manipulability maps (Figs. 3-6)"
"$bin/snake-maps" --out "$out/maps"

echo "== 2/3 Section 4 experiment, proposed vs ordinary (Figs. 8-11)"
"$bin/snake-experiment" --compare --out "$out/experiment"

echo "== 3/3 ROS 2 suite: simulator + manipulability + controller, lockstep, 30 s of sim time"
stamp=$(date +%Y%m%d-%H%M%S)
bag="$out/bag-$stamp"
if "$bin/python" -c "import snake_tools.recorder" 2>/dev/null; then
    "$bin/snake-bringup" --duration 30 --record "$bag"
    if [[ -x "$bin/snake-report" ]]; then
        "$bin/snake-report" "$bag" --out "$out/report-$stamp"
    fi
else
    bag=""
    "$bin/snake-bringup" --duration 30 --no-record --log-dir "$out/logs-$stamp"
fi

echo
echo "Outputs:"
echo "  maps:        $out/maps/ (maps.csv, maps.png, maps_normalised.png)"
echo "  experiment:  $out/experiment/ (compare_*.png, compare_summary.json, */timeseries.csv)"
if [[ -n "$bag" ]]; then
    echo "  bag:         $bag/ (open with rosbags, Foxglove, or ros2 bag info)"
    [[ -d "$out/report-$stamp" ]] && echo "  report:      $out/report-$stamp/ (summary.json, figures)"
else
    echo "  node logs:   $out/logs-$stamp/"
fi
