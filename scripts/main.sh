#!/usr/bin/env bash
# The README's main command: installs what is missing, builds, runs the default sweep (the paper
# scenario at 64..512 over every backend this machine has) into results/<host>-<UTC time>/ and
# writes the report (REPORT.md, tables, plots, snapshots) there.
#   scripts/main.sh [springbench run options]   e.g. --grid 64,128,256,512,1024,2048 for the paper's full range
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)"
out="results/$(hostname)-$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$out"
build/bench/springbench run --out "$out/sweep.h5" --snapshot "$out/snapshots" "$@"
/usr/bin/python3 scripts/report.py "$out/sweep.h5" --out "$out"
echo "springbench: results in $out/ (REPORT.md, sweep.h5)"
