#!/usr/bin/env bash
# Make the README's screenshots (docs/img/) by running the headless-Chromium tests with
# SUSPENSION_SCREENSHOT_DIR set; each test in the list writes its image there. Needs Chromium
# (scripts/setup.sh --with-browser). Extra arguments go to pytest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=env.sh
source "$here/env.sh"
cd "$SUSPENSION_ANALYSIS_ROOT"
export SUSPENSION_SCREENSHOT_DIR="$SUSPENSION_ANALYSIS_ROOT/docs/img"
export CI=true  # a missing Chromium or sample bag fails instead of skipping (no image would be made)
mkdir -p "$SUSPENSION_SCREENSHOT_DIR"
tests=(
  test/test_report_browser.py::test_screenshot_for_the_readme
  test/test_live_page.py::test_screenshot_of_the_live_page
)
python -m pytest -q "${tests[@]}" "$@"
ls -l "$SUSPENSION_SCREENSHOT_DIR"
