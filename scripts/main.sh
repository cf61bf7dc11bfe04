#!/usr/bin/env bash
# The README's main command: installs what is missing, builds, runs the default sweep (the paper
# scenario at 64..512 over every backend this machine has) into out/<host>-<UTC time>/ (git
# ignores out/) and writes the report (REPORT.md, tables, plots, snapshots) there.
#   scripts/main.sh [springbench run options]   e.g. --grid 64,128,256,512,1024,2048 for the paper's full range
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)"
out="out/$(hostname)-$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$out"
# Where the output landed, also when a step fails part way.
finished=0
trap 'status=$?; [ "$finished" = 1 ] || echo "springbench: stopped (exit $status); what was written is in $PWD/$out/" >&2' EXIT
agree_status=0
sb=build/bench/springbench
# Final states only up to 256^2, deflated, to keep the file small; later options win.
$sb run --out "$out/sweep.h5" --snapshot "$out/snapshots" --snapshot-style mesh --final-states-max 256 --compress 4 "$@"
# Every backend against the float64 model (exit 1 if one leaves its bound: reported, then passed on).
$sb agree --grid 32 --frames 50 --long-frames 300 --out "$out/agree.h5" > "$out/agree.txt" || agree_status=$?
tail -n 1 "$out/agree.txt"
/usr/bin/python3 scripts/plot_agreement.py "$out/agree.h5" --out "$out"
$sb study order --out "$out" --quiet > /dev/null
$sb study stability --out "$out" --quiet > /dev/null
/usr/bin/python3 scripts/report.py "$out/sweep.h5" --out "$out" \
  --section "$out/agreement.md" --section "$out/order.md" --section "$out/stability.md"
finished=1
echo "springbench: results in $PWD/$out/ (REPORT.md, sweep.h5, agree.h5)"
exit "$agree_status"
