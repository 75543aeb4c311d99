#!/usr/bin/env bash
# Regenerate bags/: the bundled two-lap sample bag and its truth (deterministic: fixed seed).
# Usage: scripts/make_sample_bag.sh [PYTHON]   (default: the project venv, else python3)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=env.sh
source "$here/scripts/env.sh"   # loopback-only DDS, like every script (the simulator uses no ROS)
py="${1:-}"
if [[ -z "$py" ]]; then
  if [[ -x "$here/.venv/bin/python" ]]; then py="$here/.venv/bin/python"; else py="python3"; fi
fi
cd "$here"
# Rates are lowered (IMU and potentiometers 50 Hz) to keep bag + truth a few MB (the bag is
# zstd-compressed MCAP, the truth gzipped).
PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}" "$py" -m suspension_analysis.sim.cli \
  --out bags/sample_lmp1 --laps 2 --imu-rate 50 --gps-rate 10 --pot-rate 50 --seed 1 \
  --gzip-truth --overwrite
