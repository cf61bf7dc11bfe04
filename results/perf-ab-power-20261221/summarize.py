#!/usr/bin/python3
"""Prints the table of results/perf-ab-power-20261221/README.md from its logs/: per run of
perf_ab.sh on the planted regression, the first gate's change and p per benchmark, whether a
confirmation ran, and the verdict (exit 1 = caught)."""
import glob, os, re
here = os.path.dirname(os.path.abspath(__file__))
row = re.compile(r"^\s+frame/cpu_omp/(\w+)/64/manual_time\s+\S+ \S+\s+\S+ \S+\s+(\S+)\s+(\S+)\s+(\d+/\d+)\s+(\S+)")
for setting, pattern in (("6 rounds", "run-*.log"), ("12 rounds", "r12-*.log")):
    caught = 0
    files = sorted(glob.glob(os.path.join(here, "logs", pattern)))
    for path in files:
        text = open(path).read()
        first = text.split("perf_gate: 2 compared")[0] if "perf_gate: 2 compared" in text else text
        cells = [f"{m.group(1)} {m.group(2)} (p {m.group(3)}, {m.group(4)}, {m.group(5)})"
                 for m in map(row.match, first.splitlines()) if m]
        failed = "perf_ab: FAIL" in text
        caught += failed
        print(f"| {setting} | {os.path.basename(path)[:-4]} | {'; '.join(cells)} | "
              f"{'yes' if 'confirmation 1 of 1' in text else 'no'} | {'caught (exit 1)' if failed else 'missed (exit 0)'} |")
    print(f"{setting}: caught in {caught} of {len(files)} runs")
