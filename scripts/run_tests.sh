#!/usr/bin/env bash
# Set up the project environment (idempotent) and run the checks and the whole test suite.
# Extra arguments go to pytest (e.g. scripts/run_tests.sh -k tyre).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh" --with-browser
# shellcheck source=env.sh
source "$here/env.sh"
cd "$SUSPENSION_ANALYSIS_ROOT"
echo "[tests] ruff" >&2
ruff check suspension_analysis test bench scripts
echo "[tests] mypy" >&2
mypy
echo "[tests] pytest" >&2
python -m pytest -q "$@"
