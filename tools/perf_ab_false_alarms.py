#!/usr/bin/python3
"""perf_ab_false_alarms.py: how often the A/B perf gate (scripts/perf_ab.sh) fails a change that
changes nothing. Runs perf_ab.sh's benchmark phase RUNS times with the same program on both
sides (A/A), keeps every run's files, and counts the runs that failed.

    /usr/bin/python3 tools/perf_ab_false_alarms.py --binary BIN --runs 20 --out DIR [-- PERF_AB_OPTIONS]
    /usr/bin/python3 tools/perf_ab_false_alarms.py --analyse DIR     # the counts again, from DIR

BIN is a springbench_microbench built as perf_ab.sh builds it (Release, CUDA off). Options after
`--` go to perf_ab.sh (the defaults are its own: that is what CI runs). DIR must not exist; it
gets run-NN/ (perf_ab.sh's --out: the merged repetitions of both sides and the gate's reports),
run-NN.log (its output), and, after the last run:
  runs.csv       one row per run and benchmark: medians, change, p, the first gate's verdict and
                 whether the run failed on it (after perf_ab.sh's confirmation)
  summary.json   per run: exit status, seconds, load averages before and after; the false-alarm
                 rates (first gate alone and after confirmation), and the first gate's rate at
                 other thresholds and alphas computed from the same repetitions
A run is a false alarm when perf_ab.sh exits 1 (a regression it confirmed); "first-gate false
alarm" counts runs whose first gate flagged anything, before the confirmation.
Exit status: 0 done; 2 a bad option, an existing DIR, or a perf_ab.sh run that could not gate
(one line on stderr).
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time

SCRIPTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts")
sys.path.insert(0, SCRIPTS)
import perf_gate  # noqa: E402

PERF_AB = os.path.join(SCRIPTS, "perf_ab.sh")
THRESHOLDS = (0.05, 0.10, 0.15, 0.20)
ALPHAS = (0.01, 0.05)


def fail(msg):
    print(f"perf_ab_false_alarms: error: {msg}", file=sys.stderr)
    sys.exit(2)


def run_all(binary, runs, out, perf_ab_args):
    os.makedirs(out)
    meta = []
    for i in range(1, runs + 1):
        tag = f"run-{i:02d}"
        load0 = os.getloadavg()
        t0 = time.time()
        with open(os.path.join(out, tag + ".log"), "w") as log:
            p = subprocess.run([PERF_AB, "--binaries", binary, binary, "--out", os.path.join(out, tag), *perf_ab_args],
                               stdout=log, stderr=subprocess.STDOUT)
        secs = time.time() - t0
        if p.returncode not in (0, 1):
            fail(f"{tag}: perf_ab.sh exited {p.returncode}: see {os.path.join(out, tag + '.log')}")
        meta.append({"run": tag, "exit": p.returncode, "seconds": round(secs, 1),
                     "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t0)),
                     "loadavg_1_5_15_before": [round(x, 2) for x in load0],
                     "loadavg_1_5_15_after": [round(x, 2) for x in os.getloadavg()]})
        print(f"perf_ab_false_alarms: {tag}: exit {p.returncode} ({'FALSE ALARM' if p.returncode else 'pass'}), "
              f"{secs:.0f} s, load {load0[0]:.2f}", flush=True)
        with open(os.path.join(out, "runs.json"), "w") as f:  # what has finished, if this is cut short
            json.dump(meta, f, indent=1)
    return meta


def analyse(out):
    try:
        with open(os.path.join(out, "runs.json")) as f:
            meta = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"{out}: no readable runs.json ({e})")
    rows = []
    sweep = {(t, a): 0 for t in THRESHOLDS for a in ALPHAS}
    per_bench = {}
    for m in meta:
        d = os.path.join(out, m["run"])
        try:
            base = perf_gate.load_run(os.path.join(d, "base.json"))
            head = perf_gate.load_run(os.path.join(d, "head.json"))
        except perf_gate.InputError as e:
            fail(str(e))
        confirmed = set()
        if m["exit"] == 1:
            for name in sorted(os.listdir(d)):
                if name.startswith("confirm") and name.endswith("-gate.txt"):
                    with open(os.path.join(d, name)) as f:
                        confirmed = {l.split(": ")[1] for l in f if l.startswith("REGRESSION: ")}
        first_rows = perf_gate.compare(base, head, 0.10, 0.05, "greater")[0]
        m["first_gate_flagged"] = [r.name for r in first_rows if r.regression]
        m["confirmed"] = sorted(confirmed)
        for r in first_rows:
            rows.append({"run": m["run"], "benchmark": r.name, "base_median_s": f"{r.old:.6g}",
                         "head_median_s": f"{r.new:.6g}", "change": f"{r.change:+.4f}",
                         "p_slower": f"{r.p_slower:.4g}", "reps": f"{r.n_old}/{r.n_new}",
                         "first_gate": r.verdict(), "failed_the_run": int(r.name in confirmed)})
            pb = per_bench.setdefault(r.name, {"first_gate_flagged": 0, "confirmed": 0})
            pb["first_gate_flagged"] += int(r.regression)
            pb["confirmed"] += int(r.name in confirmed)
        for t, a in sweep:
            sweep[(t, a)] += int(any(r.change > t and r.p_slower < a for r in first_rows))
    n = len(meta)
    if n == 0:
        fail(f"{out}: runs.json lists no run")
    with open(os.path.join(out, "runs.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    summary = {
        "runs": n,
        "benchmarks_per_run": len({r["benchmark"] for r in rows}),
        "false_alarms": sum(m["exit"] == 1 for m in meta),
        "false_alarm_rate": sum(m["exit"] == 1 for m in meta) / n,
        "first_gate_false_alarms": sum(bool(m["first_gate_flagged"]) for m in meta),
        "first_gate_false_alarm_rate": sum(bool(m["first_gate_flagged"]) for m in meta) / n,
        "first_gate_rate_by_threshold_and_alpha": [
            {"threshold": t, "alpha": a, "runs_flagged": k, "rate": k / n} for (t, a), k in sorted(sweep.items())],
        "per_benchmark": per_bench,
        "seconds_per_run": {"min": min(m["seconds"] for m in meta), "max": max(m["seconds"] for m in meta),
                            "mean": round(sum(m["seconds"] for m in meta) / n, 1)},
        "run_list": meta,
    }
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")
    print(f"perf_ab_false_alarms: {n} A/A runs of {summary['benchmarks_per_run']} benchmarks: "
          f"{summary['false_alarms']} false alarm(s) after confirmation ({summary['false_alarm_rate']:.0%}), "
          f"{summary['first_gate_false_alarms']} run(s) flagged by the first gate ({summary['first_gate_false_alarm_rate']:.0%}); "
          f"{summary['seconds_per_run']['mean']:.0f} s per run")
    for s in summary["first_gate_rate_by_threshold_and_alpha"]:
        print(f"  first gate at threshold {s['threshold']:.0%}, alpha {s['alpha']:g}: {s['runs_flagged']} of {n} runs flagged")


def main():
    argv = sys.argv[1:]
    passthrough = []
    if "--" in argv:
        k = argv.index("--")
        argv, passthrough = argv[:k], argv[k + 1:]
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--binary", help="the springbench_microbench both sides run")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--out", help="a new folder for the runs")
    p.add_argument("--analyse", metavar="DIR", help="only count, from the runs already in DIR")
    p.error = lambda msg: fail(f"{msg} (see --help)")
    a = p.parse_args(argv)
    if a.analyse:
        analyse(a.analyse)
        return 0
    if not a.binary or not a.out:
        fail("--binary and --out are needed (or --analyse DIR)")
    if not (os.path.isfile(a.binary) and os.access(a.binary, os.X_OK)):
        fail(f"--binary {a.binary} is not an executable file")
    if os.path.exists(a.out):
        fail(f"--out {a.out} exists already (results are never overwritten): name a new folder")
    if a.runs < 1:
        fail("--runs must be at least 1")
    run_all(os.path.abspath(a.binary), a.runs, a.out, passthrough)
    analyse(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
