#!/usr/bin/env bash
# One entry point for README's two commands.
#   scripts/setup.sh demo   install what is missing, then run the demo on built-in defaults
#   scripts/setup.sh test   install what is missing, then run ctest and pytest
# Installs: Debian packages (compiler, CMake, Ceres, Eigen, FLANN, nlohmann-json, Python venv),
# a virtual environment in .venv with totalcapture and its Python dependencies.
# Caches: pip's cache and ~/.cache/totalcapture (the MakeHuman wheel, built models and Adam).
set -euo pipefail
mode="${1:-}"
case "$mode" in demo|test) ;; *) echo "usage: $0 demo|test" >&2; exit 2;; esac
cd "$(dirname "$0")/.."

APT_PACKAGES=(build-essential cmake pkg-config git python3 python3-dev python3-venv python3-pip
              libceres-dev libeigen3-dev libflann-dev nlohmann-json3-dev
              libjs-three)    # three.js, vendored into the run report's 3D viewer (report/viewer.py)
# The tests also open the report and the exports in real clients.
if [ "$mode" = test ]; then
  APT_PACKAGES+=(chromium        # the report in a real browser (Playwright drives it)
                 blender         # the GLB and BVH exports imported by Blender (about 85 s to install)
                 python3-numpy)  # Blender's glTF importer needs numpy in the system Python
fi
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "== installing Debian packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "== creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
VPY=.venv/bin/python
# (the venv's own pip is recent enough; upgrading it would need the network on every run)
echo "== installing totalcapture (builds the C++ core; a few minutes the first time)"
"$VPY" -m pip install -q ".[test]"

if [ "$mode" = demo ]; then
  exec .venv/bin/totalcapture demo --out demo_output
fi

mkdir -p build
echo "== building the part models and Frank (cached after the first run; the tests learn their own small Adams)"
.venv/bin/totalcapture model build --adam none > build/models.txt
cat build/models.txt

echo "== C++ tests (ctest)"
cmake -S . -B build/ctest -DCMAKE_BUILD_TYPE=Release -DPython_EXECUTABLE="$PWD/$VPY" > build/ctest.log 2>&1 || { cat build/ctest.log; exit 1; }
cmake --build build/ctest -j"$(nproc)" >> build/ctest.log 2>&1 || { tail -50 build/ctest.log; exit 1; }
# The real-model checks (rest pose, Jacobian vs central differences) run once per part.
while read -r name path; do
  case "${name%:}" in body|frank|adam) continue;; esac   # body below; Frank and Adam are not part models
  echo "-- real-model checks on ${name%:}"
  TC_TEST_MODEL="$path" ctest --test-dir build/ctest -R real_model --output-on-failure
done < build/models.txt
TC_TEST_MODEL="$(awk '$1 == "body:" {print $2}' build/models.txt)" \
  ctest --test-dir build/ctest --output-on-failure

echo "== Python tests (pytest)"
# Run from tests/ so the installed package, not the source tree, is what gets imported.
cd tests && "../$VPY" -m pytest -q -p no:cacheprovider python
