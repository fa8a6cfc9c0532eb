#!/usr/bin/env bash
# Set up pipeslam on a fresh Debian machine (Python 3.11, root) and run one job.
#
#   bash scripts/setup.sh demo     # install, then simulate + run + report + eval the demo mission
#   bash scripts/setup.sh test     # install (with dev extras), then run the whole test suite
#   bash scripts/setup.sh          # install only
#
# Safe to run twice: system packages are installed only when missing, the
# virtual environment (.venv beside this repository's pyproject.toml) is reused.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${PIPESLAM_VENV:-$repo/.venv}"
job="${1:-install}"
shift || true

# --- system libraries the wheels need --------------------------------------
# open3d's libOpen3D links libusb, GL/EGL and X11 client libraries; a bare
# Debian has none of them. venv needs python3-venv (ensurepip) on Debian.
need=()
for pkg in libusb-1.0-0 libgl1 libegl1 libx11-6 libudev1; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
python3 -c "import ensurepip, venv" 2>/dev/null || need+=("python3-venv")
# the test suite renders report.html in a real headless browser (Debian's Chromium)
if [ "$job" = "test" ]; then
  dpkg-query -W -f='${Status}' chromium 2>/dev/null | grep -q "install ok installed" || need+=("chromium")
fi
if [ "${#need[@]}" -gt 0 ]; then
  echo "setup: installing system packages: ${need[*]}" >&2
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo_cmd apt-get update -qq
  $sudo_cmd apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi

# --- the virtual environment -------------------------------------------------
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating virtual environment $venv" >&2
  python3 -m venv "$venv"
fi
extras=""
[ "$job" = "test" ] && extras="[dev]"
stamp="$venv/.pipeslam-installed$extras"
# an install with the dev extras also satisfies a plain one (demo after test)
fresh() { [ -f "$1" ] && [ ! "$repo/pyproject.toml" -nt "$1" ]; }
if ! fresh "$stamp" && ! fresh "$venv/.pipeslam-installed[dev]"; then
  echo "setup: installing pipeslam$extras and its dependencies" >&2
  "$venv/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$venv/bin/python" -m pip install -q -e "$repo$extras"
  touch "$stamp"
fi

# --- the job -----------------------------------------------------------------
cd "$repo"
case "$job" in
  demo)    exec "$venv/bin/pipeslam" demo "$@" ;;
  test)    PIPESLAM_REQUIRE_BROWSER=1 exec "$venv/bin/python" -m pytest -n 2 "$@" ;;
  install) echo "setup: done; activate with: source $venv/bin/activate" >&2 ;;
  *)       exec "$venv/bin/pipeslam" "$job" "$@" ;;
esac
