#!/usr/bin/python3
"""Prints, for each microbenchmark JSON here, its commit, CPU and each benchmark's median ms per
frame and node updates per second, and cpu_omp's speed over cpu_scalar_reference (and cpu_naive).
Usage: /usr/bin/python3 summarize.py [FILE.json ...] (default: every cpu_reference_*.json here)."""
import glob
import json
import os
import sys

files = sys.argv[1:] or sorted(glob.glob(os.path.join(os.path.dirname(os.path.abspath(__file__)), "cpu_reference_*.json")))
for path in files:
    with open(path) as f:
        doc = json.load(f)
    ctx = doc["context"]
    med = {}
    for b in doc["benchmarks"]:
        if b.get("aggregate_name") == "median":
            med[b["run_name"].split("/")[1]] = (b["real_time"], b["node_updates_per_s"], b.get("label", ""))
    ref = med["cpu_scalar_reference"][0]
    omp = med["cpu_omp"]
    simd = next((p.split("=")[1] for p in omp[2].split() if p.startswith("cpu_simd=")), "?")
    line = (f"{os.path.basename(path)}: commit {ctx['springbench_commit']}, {ctx['cpu_model']} ({ctx['num_cpus']} CPUs); "
            f"cpu_omp [{simd}, 1 thread] {omp[0]:.3f} ms ({omp[1] / 1e6:.1f} M/s); "
            f"cpu_scalar_reference {ref:.3f} ms ({med['cpu_scalar_reference'][1] / 1e6:.1f} M/s); "
            f"cpu_omp / reference {ref / omp[0]:.2f}x")
    if "cpu_naive" in med:
        line += f"; cpu_naive {med['cpu_naive'][0]:.3f} ms, cpu_omp / cpu_naive {med['cpu_naive'][0] / omp[0]:.2f}x"
    print(line)
