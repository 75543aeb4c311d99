#!/usr/bin/env bash
# Build the project environment from the project's own files: a venv in .venv with the pinned
# wheels (requirements.lock), the interface package suspension_analysis_msgs built by rosidl and
# installed into it, and this package installed with `pip install .` (so the ament index is right).
# Idempotent: each step is skipped when the inputs it depends on have not changed.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=env.sh
source "$here/env.sh"
root="$SUSPENSION_ANALYSIS_ROOT"
venv="$SUSPENSION_VENV"
stamps="$venv/.stamps"
# The interpreter of the venv: $PYTHON if set, else Debian's own python3.11 when it is there with its
# venv module and headers (built with profile-guided and link-time optimisation: the nodes' per-sample
# Python ran 4-13 % faster, a pure-Python loop ~20 %, than on a python3.11 built from source without them,
# as pyenv builds it), else python3 from PATH.
py="${PYTHON:-}"
if [ -z "$py" ]; then
  py=python3
  if [ -x /usr/bin/python3.11 ] && [ -f /usr/include/python3.11/Python.h ] \
    && /usr/bin/python3.11 -c 'import ensurepip, venv' 2>/dev/null; then
    py=/usr/bin/python3.11
  fi
fi
with_browser=0
for arg in "$@"; do
  case "$arg" in
    --with-browser) with_browser=1 ;;
    *) echo "usage: scripts/setup.sh [--with-browser]" >&2; exit 2 ;;
  esac
done

log() { printf '[setup] %s\n' "$*" >&2; }
digest() { (cd "$root" && cat "$@" | sha256sum | cut -d' ' -f1); }
fresh() { [ -f "$stamps/$1" ] && [ "$(cat "$stamps/$1")" = "$2" ]; }
mark() { mkdir -p "$stamps"; printf '%s' "$2" > "$stamps/$1"; }

if [ ! -x "$venv/bin/python" ]; then
  log "creating virtual environment $venv ($("$py" -c 'import sys; print(sys.executable, sys.version.split()[0])'))"
  "$py" -m venv "$venv"
fi

# 1. Pinned wheels.
lock_hash=$(digest requirements.lock)
if ! fresh requirements "$lock_hash"; then
  log "installing pinned wheels (requirements.lock)"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$root/requirements.lock" 2>&1 | { grep -v "^WARNING: Location" || true; }
  mark requirements "$lock_hash"
fi

# 2. Interface package (rosidl via the pip-installed ament_cmake).
msg_hash=$( (cd "$root" && find msg_defs -type f | sort | xargs cat; cat requirements.lock) | sha256sum | cut -d' ' -f1)
if ! fresh msgs "$msg_hash"; then
  log "building interface package suspension_analysis_msgs"
  build="$root/build/suspension_analysis_msgs"
  rm -rf "$build"; mkdir -p "$build"
  (
    cd "$build"
    export CMAKE_PREFIX_PATH="$venv"
    cmake "$root/msg_defs" -DCMAKE_INSTALL_PREFIX="$venv" -DPython3_EXECUTABLE="$venv/bin/python" \
      -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > cmake.log 2>&1 || { tail -30 cmake.log >&2; exit 1; }
    make -j"$(nproc)" install > make.log 2>&1 || { grep -iE 'error' make.log | head -30 >&2; exit 1; }
  )
  mark msgs "$msg_hash"
fi

# 3. This package, installed (not editable) so that data files and the ament index are in place.
pkg_hash=$( (cd "$root" && git ls-files -co --exclude-standard -- suspension_analysis config launch resource \
  setup.py setup.cfg package.xml msg_defs 2>/dev/null | sort | xargs cat) | sha256sum | cut -d' ' -f1)
if ! fresh package "$pkg_hash" || [ ! -x "$venv/bin/bag_to_report" ]; then
  log "installing suspension_analysis"
  # --use-pep517: built as a wheel, whose console scripts land in the venv's bin/ (then linked below). An
  # older pip without the wheel package (Debian's 23.0) otherwise runs `setup.py install`, which honours
  # setup.cfg's install_scripts and puts them in lib/suspension_analysis only.
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
    --use-pep517 --force-reinstall "$root"
  # colcon layout: `ros2 run suspension_analysis <exe>` looks in <prefix>/lib/suspension_analysis.
  libexec="$venv/lib/suspension_analysis"
  mkdir -p "$libexec"
  "$venv/bin/python" - "$venv" "$libexec" <<'PY'
import importlib.metadata as md, os, sys
venv, libexec = sys.argv[1], sys.argv[2]
for ep in md.distribution("suspension_analysis").entry_points:
    if ep.group == "console_scripts":
        target = os.path.join(venv, "bin", ep.name)
        link = os.path.join(libexec, ep.name)
        if os.path.lexists(link):
            os.remove(link)
        os.symlink(target, link)
PY
  rm -rf "$root/build/lib" "$root/build/bdist."* "$root"/*.egg-info
  mark package "$pkg_hash"
fi
# 4. Debian's chromium for the browser tests and strace for the loopback-only traffic test (only with
#    --with-browser, which scripts/run_tests.sh passes).
missing=""
if [ "$with_browser" = 1 ]; then
  command -v chromium > /dev/null 2>&1 || missing="$missing chromium"
  command -v strace > /dev/null 2>&1 || missing="$missing strace"
fi
if [ -n "$missing" ]; then
  log "installing Debian packages for the tests:$missing"
  sudo_cmd=""
  [ "$(id -u)" = 0 ] || sudo_cmd="sudo"
  # shellcheck disable=SC2086 # the package list is meant to split
  $sudo_cmd apt-get install -y -q $missing > /dev/null 2>&1 || {
    $sudo_cmd apt-get update -q > /dev/null && $sudo_cmd apt-get install -y -q $missing > /dev/null; }
fi
log "environment ready: $venv"
