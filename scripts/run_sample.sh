#!/usr/bin/env bash
# Set up the project environment (idempotent) and run the main job on the bundled sample bag:
# bag_to_report writes out/sample_report/{report.html,results.csv,summary.json,results_bag/}.
# Usage: scripts/run_sample.sh [BAG [OUT_DIR]]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
# shellcheck source=env.sh
source "$here/env.sh"
cd "$SUSPENSION_ANALYSIS_ROOT"
bag="${1:-bags/sample_lmp1/bag}"
out="${2:-out/sample_report}"
bag_info "$bag"
# The sample's datum (its start line) makes positions comparable with bags/sample_lmp1/truth.csv.gz.
datum=()
[ "$bag" = "bags/sample_lmp1/bag" ] && datum=(--datum 41.95,-4.85,760)
bag_to_report "$bag" --out "$out" --force "${datum[@]}"
python - "$out/summary.json" <<'PY'
import json, sys
from suspension_analysis.report.units import lap_time_text, speed_text
s = json.load(open(sys.argv[1]))
print(f"session: {s['duration_s']:.1f} s, {s['distance_m'] / 1000:.2f} km, {len(s['laps'])} laps, "
      f"top speed {speed_text(s['speed_max_mps'])}")
for lap in s["laps"]:
    print(f"  lap {lap['lap']}: {lap_time_text(lap['time_s'])}")
PY
echo "report: $out/report.html"
