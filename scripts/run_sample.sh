#!/usr/bin/env bash
# Set up the project environment (idempotent) and run the main job on the bundled sample bag:
# replay bags/sample through ROS 2 (loopback only) into a recorder, then print what was
# received next to what the bag holds.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
# shellcheck source=env.sh
source "$here/env.sh"
cd "$SUSPENSION_ANALYSIS_ROOT"
bag="${1:-bags/sample_lmp1/bag}"
out="${2:-out/sample_received}"
rm -rf "$out"
mkdir -p "$(dirname "$out")"
echo "== the bag" >&2
bag_info "$bag"
echo "== replaying it over ROS 2 (loopback) into bag_record" >&2
bag_record --ros-args -p output:="$out" \
  -p topics:="['/imu/data','/gps/fix','/gps/vel','/suspension/travel']" -p duration_s:=600.0 &
recorder=$!
trap 'kill -INT $recorder 2>/dev/null || true' EXIT
bag_replay --ros-args -p bag:="$bag" -p rate:=4.0 -p wait_for_subscribers:=1
kill -INT $recorder
wait $recorder || true
trap - EXIT
echo "== received" >&2
bag_info "$out"
