#!/usr/bin/env bash
# What device_session.sh brought back, into a results/ folder with its reports, in one command:
#
#   scripts/ingest_device_session.sh FILES_AT RESULT_DIR TITLE
#
# FILES_AT is the device tool's folder of the files that came back (the session's $OUT). The
# script copies the HDF5 files, unpacks logs.tar.gz (logs/), snapshots.tar.gz (snapshots/) and
# profile.tar.gz (profile/), then writes with scripts/report.py:
#   RESULT_DIR/REPORT.md   from sweep_roofline.h5, with logs/scaling_t<T>.h5 as --scaling
#                          (without the roofline, RESULT_DIR/cpu/ from the scaling files alone)
#   RESULT_DIR/stiff/      from sweep_stiff.h5
#   RESULT_DIR/render/     from render.h5
# and, where their inputs came back, profile/ncu_summary.md (scripts/ncu_summary.py over every
# profile/<label>/) and gl_tiles.md (timing_tables.py variants workgroup over the roofline's
# gl_compute runs and logs/gl_tile_*.h5). The A/B gate's verdict (logs/ab/) is printed. A missing
# input is one line saying so, not an error.
# RESULT_DIR must not exist: results are never overwritten. COMMANDS.md and notes.md stay for a
# person to write (what ran, on which card, what it shows); the step lines of every log, with
# their exit statuses, are printed at the end to start from.
set -u
usage() { echo "usage: ingest_device_session.sh FILES_AT RESULT_DIR TITLE" >&2; exit 2; }
[ $# -eq 3 ] || usage
src=$1 dst=$2 title=$3
cd "$(dirname "$0")/.."
py=/usr/bin/python3
[ -d "$src" ] || { echo "ingest: $src is not a folder" >&2; exit 2; }
[ -e "$dst" ] && { echo "ingest: $dst exists already (never overwritten): name a new folder" >&2; exit 2; }
mkdir -p "$dst"
for f in "$src"/*.h5; do [ -e "$f" ] && cp "$f" "$dst/"; done
for pack in logs snapshots; do
  if [ -f "$src/$pack.tar.gz" ]; then mkdir -p "$dst/$pack" && tar -xzf "$src/$pack.tar.gz" -C "$dst/$pack"
  else echo "ingest: no $pack.tar.gz came back"; fi
done
if [ -f "$src/profile.tar.gz" ]; then tar -xzf "$src/profile.tar.gz" -C "$dst"; else echo "ingest: no profile.tar.gz came back"; fi
# logs.tar.gz holds the session's profile/ too (it is under the logs folder there): keep one copy.
if [ -d "$dst/logs/profile" ] && [ -d "$dst/profile" ] && diff -rq "$dst/logs/profile" "$dst/profile" >/dev/null; then
  rm -rf "$dst/logs/profile"
  echo "ingest: logs/profile is profile/ again: removed"
fi
# The thread-scaling files: the session wrote them into logs/ (the tool brings back 8 files).
scaling=()
for t in 1 2 4 8 16; do [ -f "$dst/logs/scaling_t$t.h5" ] && scaling+=(--scaling "$dst/logs/scaling_t$t.h5"); done
report() {  # report FILE OUT TITLE [report.py options]: only where FILE came back
  local file=$1 out=$2 what=$3; shift 3
  if [ -f "$file" ]; then $py scripts/report.py "$file" "$@" --out "$out" --title "$what"
  else echo "ingest: no $(basename "$file"): no report in $out"; fi
}
if [ -f "$dst/sweep_roofline.h5" ]; then
  report "$dst/sweep_roofline.h5" "$dst" "$title" "${scaling[@]}"
elif [ ${#scaling[@]} -gt 0 ]; then  # the CPU's thread scaling alone, from its own files
  report "${scaling[1]}" "$dst/cpu" "$title: cpu_omp's thread scaling" "${scaling[@]}"
  echo "ingest: no sweep_roofline.h5: the thread scaling's report is in $dst/cpu"
else
  echo "ingest: no sweep_roofline.h5 and no scaling files: no main report"
fi
report "$dst/sweep_stiff.h5" "$dst/stiff" "$title: stiff_cloth"
report "$dst/render.h5" "$dst/render" "$title: the renderers and render paths"
if [ -d "$dst/profile" ]; then
  labels=()
  for d in "$dst"/profile/*/; do [ -d "$d" ] && labels+=("$(basename "$d")"); done
  if [ ${#labels[@]} -gt 0 ]; then
    (cd "$dst/profile" && $py ../../../scripts/ncu_summary.py "${labels[@]}" >ncu_summary.md) &&
      echo "ingest: wrote $dst/profile/ncu_summary.md (${labels[*]})"
  fi
fi
tiles=()
for f in "$dst"/logs/gl_tile_*.h5; do [ -f "$f" ] && tiles+=("$f"); done
if [ ${#tiles[@]} -gt 0 ] && [ -f "$dst/sweep_roofline.h5" ]; then
  $py scripts/timing_tables.py variants workgroup "$dst/sweep_roofline.h5" "${tiles[@]}" --backend gl_compute \
    --out "$dst/gl_tiles.md" &&
    echo "ingest: wrote $dst/gl_tiles.md"
fi
# The A/B gate on the card (issue 17): its table stays in logs/ab/gate.txt; the verdict is shown.
if [ -f "$dst/logs/ab/gate.txt" ]; then
  echo "ingest: the GPU A/B gate (logs/ab/gate.txt, builds in logs/ab_commits.txt):"
  grep -h "^perf_ab: \(pass\|FAIL\)\|^perf_gate: .* -- " "$dst/logs/ab.log" "$dst/logs/ab/gate.txt" 2>/dev/null | tail -3
fi
echo "ingest: the steps that ran (logs/*.log), for COMMANDS.md:"
grep -h '^==== ' "$dst"/logs/*.log 2>/dev/null | head -120
