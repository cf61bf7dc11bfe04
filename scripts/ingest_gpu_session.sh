#!/usr/bin/env bash
# What scripts/gpu_session.sh wrote on a GPU host, into a results/ folder with its reports:
#
#   scripts/ingest_gpu_session.sh SESSION_OUT RESULT_DIR TITLE
#
# SESSION_OUT is the session's OUT folder, brought back from the host: one folder per phase that
# ran (tests, sweep, roofline, render, cpu, baseline, profile, scaling). RESULT_DIR (which must not exist:
# results are never overwritten) gets the same folders without what results/ does not keep (Nsight
# Compute's .ncu-rep reports, whose CSV exports stay, and the snapshots of grids other than 128^2,
# 512^2 and 2048^2), and the reports, where their inputs came back:
#   sweep/REPORT.md         scripts/report.py of sweep/sweep.h5 (the paper's tables), with the cpu
#                           phase's cpu/scaling_t<T>.h5 as --scaling
#   sweep/stiff/REPORT.md   of sweep/sweep_stiff.h5
#   roofline/REPORT.md      of roofline/roofline.h5, and roofline/blocks.md and workgroups.md
#                           (scripts/timing_tables.py variants over the launch-shape files)
#   render/REPORT.md        of render/render.h5
#   cpu/REPORT.md           of the thread-scaling files alone
#   scaling/report/REPORT.md
#                           of scaling/strong.h5 and scaling/weak.h5 together (cuda_multi's
#                           scaling over GPUs), made again here so that it names the files where
#                           results/ keeps them; a host with one GPU's scaling/SKIP is printed
#   tests/agreement.md      scripts/plot_agreement.py of tests/agree.h5, with its plots
#   profile/ncu_summary.md  scripts/ncu_summary.py over every profile/<label>/
# The A/B gate's verdict (baseline/ab/) is printed, and so is where a baseline for
# results/baselines/ is. A missing input is one line saying so, not an error. COMMANDS.md and
# notes.md stay for a person to write (what ran, on which card, what it shows); the step lines of
# every log, with their exit statuses, are printed at the end to start from.
set -u
usage() { echo "usage: ingest_gpu_session.sh SESSION_OUT RESULT_DIR TITLE" >&2; exit 2; }
[ $# -eq 3 ] || usage
src=$1 dst=$2 title=$3
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=find_python.sh
source "$here/find_python.sh"
py=$(find_python numpy h5py matplotlib)
[ -n "$py" ] || { echo "ingest: no Python with numpy, h5py and matplotlib (set PYTHON)" >&2; exit 2; }
[ -d "$src" ] || { echo "ingest: $src is not a folder" >&2; exit 2; }
[ -e "$dst" ] && { echo "ingest: $dst exists already (never overwritten): name a new folder" >&2; exit 2; }
phases=()
for p in tests sweep roofline render cpu baseline profile scaling; do [ -d "$src/$p" ] && phases+=("$p"); done
[ ${#phases[@]} -gt 0 ] || { echo "ingest: $src holds no phase folder of gpu_session.sh" >&2; exit 2; }
mkdir -p "$dst" || exit 2
for p in "${phases[@]}"; do cp -R "$src/$p" "$dst/"; done
removed=$(find "$dst" -name '*.ncu-rep' -print -delete | wc -l)
[ "$removed" -gt 0 ] && echo "ingest: left out $removed Nsight Compute report(s) (.ncu-rep; their CSV exports are kept)"
find "$dst" -path '*/snapshots/*.png' ! -name '*_128.png' ! -name '*_512.png' ! -name '*_2048.png' -delete

report() {  # report FILE OUT TITLE [report.py options]: only where FILE came back
  local file=$1 out=$2 what=$3
  shift 3
  if [ -f "$file" ]; then "$py" "$here/report.py" "$file" "$@" --out "$out" --title "$what"
  else echo "ingest: no ${file#"$dst"/}: no report in ${out#"$dst"/}"; fi
}
scaling=()
for f in "$dst"/cpu/scaling_t*.h5; do [ -f "$f" ] && scaling+=(--scaling "$f"); done
report "$dst/sweep/sweep.h5" "$dst/sweep" "$title" "${scaling[@]}"
report "$dst/sweep/sweep_stiff.h5" "$dst/sweep/stiff" "$title: stiff_cloth"
report "$dst/roofline/roofline.h5" "$dst/roofline" "$title: the roofline"
report "$dst/render/render.h5" "$dst/render" "$title: the renderers and render paths"
if [ ${#scaling[@]} -gt 0 ]; then
  report "${scaling[1]}" "$dst/cpu" "$title: cpu_omp's thread scaling" "${scaling[@]}"
fi
if [ -d "$dst/scaling" ]; then
  # The strong and weak series in one report: the weak series takes a run from strong.h5.
  multi=()
  for f in "$dst/scaling/strong.h5" "$dst/scaling/weak.h5"; do [ -f "$f" ] && multi+=("$f"); done
  if [ ${#multi[@]} -gt 0 ]; then
    "$py" "$here/report.py" "${multi[@]}" --out "$dst/scaling/report" --title "$title: cuda_multi's scaling"
  elif [ -f "$dst/scaling/SKIP" ]; then
    echo "ingest: scaling: $(head -1 "$dst/scaling/SKIP")"
  else
    echo "ingest: no scaling/strong.h5 or scaling/weak.h5: no report in scaling/report"
  fi
fi
variants() {  # variants ATTRIBUTE BACKEND PATTERN OUT: the launch shapes beside the roofline's default
  local files=()
  for f in "$dst"/roofline/$3; do [ -f "$f" ] && files+=("$f"); done
  [ ${#files[@]} -gt 0 ] && [ -f "$dst/roofline/roofline.h5" ] || return 0
  "$py" "$here/timing_tables.py" variants "$1" "$dst/roofline/roofline.h5" "${files[@]}" --backend "$2" --out "$4" &&
    echo "ingest: wrote ${4#"$dst"/}"
}
variants block cuda_smem 'block_*.h5' "$dst/roofline/blocks.md"
variants workgroup gl_compute 'workgroup_*.h5' "$dst/roofline/workgroups.md"
if [ -f "$dst/tests/agree.h5" ]; then
  "$py" "$here/plot_agreement.py" "$dst/tests/agree.h5" --out "$dst/tests"
else
  echo "ingest: no tests/agree.h5: no agreement plots"
fi
if [ -d "$dst/profile" ]; then
  labels=()
  for d in "$dst"/profile/*/; do [ -d "$d" ] && labels+=("$(basename "$d")"); done
  if [ ${#labels[@]} -gt 0 ]; then
    (cd "$dst/profile" && "$py" "$here/ncu_summary.py" "${labels[@]}" >ncu_summary.md) &&
      echo "ingest: wrote profile/ncu_summary.md (${labels[*]})"
  fi
fi
for md in "$dst"/baseline/*.md; do
  [ -f "$md" ] && [ -f "${md%.md}.json" ] &&
    echo "ingest: a perf-gate baseline: ${md#"$dst"/} and its .json (results/baselines/README.md says when to commit it)"
done
if [ -f "$dst/baseline/ab/gate.txt" ]; then
  echo "ingest: the GPU A/B gate (baseline/ab/gate.txt, builds in baseline/ab_commits.txt):"
  grep -h "^perf_ab: \(pass\|FAIL\)\|^perf_gate: .* -- " "$dst/baseline/ab.log" "$dst/baseline/ab/gate.txt" 2>/dev/null | tail -3
fi
echo "ingest: the steps that ran (<phase>/*.log), for COMMANDS.md:"
grep -H '^==== ' "$dst"/*/*.log 2>/dev/null | sed "s|^$dst/||" | head -200
